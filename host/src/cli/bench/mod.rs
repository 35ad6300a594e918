//! `twinarm bench ...`: one file per benchmark. Figures are JSON on stdout;
//! timings mean something only in a release build.

pub(crate) mod collision;
pub(crate) mod env;
pub(crate) mod ik;
pub(crate) mod ipc;
pub(crate) mod lateness;
pub(crate) mod perception;
pub(crate) mod policy;
pub(crate) mod train;

/// `v` rounded to two decimals (for microseconds: 10 ns, below timer noise).
pub(crate) fn two_decimals(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

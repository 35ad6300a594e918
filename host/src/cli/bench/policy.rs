//! `twinarm bench policy`: per-step inference time of one random-weight
//! policy network, three ways: the core's int8 pass, tract on the float ONNX
//! file, tract on the int8 ONNX file.

use core::hint::black_box;
use std::io::{self, Write};
use std::time::Instant;

use serde::Serialize;
use tract_onnx::prelude::{IntoTValue, Tensor, TractError, tvec};
use twinarm_shared::OBS_DIM;

use crate::cli::bench::two_decimals;
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::onnx::{self, ExportMeta, LoadedPolicy, MlpWeights};
use crate::stats::quantile;

/// Arguments of `twinarm bench policy`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchPolicyArgs {
    /// Timed forward passes per runtime
    #[arg(long, value_name = "N", default_value_t = 20_000,
          value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    steps: u64,
    /// Seed of the random weights and observations
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
}

/// What `twinarm bench policy` prints (medians, microseconds per forward pass).
#[derive(Debug, Serialize)]
struct BenchPolicyJson {
    steps: u64,
    seed: u64,
    /// The core's integer kernel on this machine (`avx2`, `sse2` or `portable`).
    core_kernel: &'static str,
    core_int8_us: f64,
    tract_f32_us: f64,
    tract_int8_us: f64,
    /// 99th percentiles of the same.
    core_int8_p99_us: f64,
    tract_f32_p99_us: f64,
    tract_int8_p99_us: f64,
    /// Largest |int8 - float| logit over the timed observations.
    max_int8_error: f32,
}

fn median_p99(mut times_us: Vec<f64>) -> (f64, f64) {
    times_us.sort_by(f64::total_cmp);
    let q = |p| two_decimals(quantile(&times_us, p).unwrap_or(f64::NAN));
    (q(0.5), q(0.99))
}

fn time_tract(file: &LoadedPolicy, batch: &[[f32; OBS_DIM]]) -> Result<Vec<f64>, CmdError> {
    let fail = |e: TractError| CmdError::Output(format!("tract: {e:#}"));
    let mut state = file.plan().spawn().map_err(fail)?;
    let mut times = Vec::with_capacity(batch.len());
    for obs in batch {
        let start = Instant::now();
        let input = Tensor::from_shape(&[1, OBS_DIM], obs).map_err(fail)?;
        let out = state.run(tvec![input.into_tvalue()]).map_err(fail)?;
        black_box(&out);
        times.push(start.elapsed().as_secs_f64() * 1e6);
    }
    Ok(times)
}

pub(crate) fn run(args: &BenchPolicyArgs) -> Result<Output, CmdError> {
    if cfg!(debug_assertions) {
        let _ = writeln!(
            io::stderr(),
            "twinarm: note: debug build; for timings run the release build"
        );
    }
    let n = usize::try_from(args.steps).map_err(|_| InputError::new("--steps", "too large"))?;
    let weights = MlpWeights::random_policy(args.seed);
    let q = onnx::quantize(&weights, None).map_err(|e| CmdError::Output(e.to_string()))?;
    let meta = ExportMeta::default();
    let bad = |e: onnx::ImportError| CmdError::Output(e.to_string());
    let float_bytes = onnx::float_onnx_bytes(&weights, &meta).map_err(|e| CmdError::Output(e.to_string()))?;
    let int8_bytes = onnx::int8_onnx_bytes(&q, &meta).map_err(|e| CmdError::Output(e.to_string()))?;
    let float_file = onnx::load_bytes(&float_bytes, "bench.onnx").map_err(bad)?;
    let int8_file = onnx::load_bytes(&int8_bytes, "bench.int8.onnx").map_err(bad)?;
    let core = onnx::to_core(&q).map_err(|e| CmdError::Output(e.to_string()))?;
    let calibration = onnx::default_calibration();
    let batch: Vec<[f32; OBS_DIM]> = calibration
        .iter()
        .cycle()
        .skip(args.seed as usize % 7)
        .take(n)
        .copied()
        .collect();

    let mut core_times = Vec::with_capacity(n);
    let mut max_err = 0.0_f32;
    for obs in &batch {
        let start = Instant::now();
        let logits = core.forward(black_box(obs));
        black_box(&logits);
        core_times.push(start.elapsed().as_secs_f64() * 1e6);
    }
    for obs in batch.iter().take(1000) {
        let float = weights.forward(obs);
        let int8 = core.forward(obs);
        for (a, b) in float.iter().zip(int8.iter()) {
            max_err = max_err.max((a - b).abs());
        }
    }
    let tract_f32 = time_tract(&float_file, &batch)?;
    let tract_int8 = time_tract(&int8_file, &batch)?;
    let (core_m, core_p) = median_p99(core_times);
    let (f32_m, f32_p) = median_p99(tract_f32);
    let (i8_m, i8_p) = median_p99(tract_int8);
    Output::json(
        &BenchPolicyJson {
            steps: args.steps,
            seed: args.seed,
            core_kernel: twinarm_rt_core::policy::int8_kernel(),
            core_int8_us: core_m,
            tract_f32_us: f32_m,
            tract_int8_us: i8_m,
            core_int8_p99_us: core_p,
            tract_f32_p99_us: f32_p,
            tract_int8_p99_us: i8_p,
            max_int8_error: max_err,
        },
        0,
    )
}

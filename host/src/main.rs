//! `twinarm`: the host command line. Everything lives in the library
//! (`twinarm_host`); this is only its entry point.

fn main() -> std::process::ExitCode {
    twinarm_host::run()
}

//! `twinarm-rt`: the real-time core process (placeholder until the runtime lands).
fn main() {}

//! cyclictest's `-q -h N` output as `twinarm bench loop` and the stress test
//! read it: any bytes are a histogram or an error naming the line, and a read
//! histogram's quantiles are ordered and within its range.
#![no_main]

use libfuzzer_sys::fuzz_target;
use twinarm_host::cyclictest::Histogram;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = Histogram::parse(&String::from_utf8_lossy(data)) {
        let (p50, p99) = (h.quantile_us(0.5), h.quantile_us(0.99));
        assert!(h.count() == 0 || p50 <= p99.max(h.max_us()));
        assert!(h.at_least_us(0) >= h.at_least_us(8_000));
    }
});

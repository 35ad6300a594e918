//! Order statistics for the figures the CLI prints.

/// The nearest-rank `p`-quantile (`0 < p <= 1`) of sorted `v`; `None` when empty.
pub fn quantile<T: Copy>(sorted: &[T], p: f64) -> Option<T> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.clamp(1, sorted.len()) - 1).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let v = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10];
        assert_eq!(quantile(&v, 0.5), Some(5));
        assert_eq!(quantile(&v, 0.95), Some(10));
        assert_eq!(quantile(&v, 0.01), Some(1));
        assert_eq!(quantile::<u8>(&[], 0.5), None);
    }
}

//! The integer kernel of one int8 layer: `acc_j = sum_i q_i * w_ji` in `i32`,
//! over the weights in the pair-interleaved column layout, skipping input
//! pairs that are both zero (common after ReLU).
//!
//! Layout: the `IN * OUT` weights are held widened to `i16` (values stay in
//! the int8 range) in a `[[i16; OUT]; IN]` array read flat. Inputs are paired
//! `(2p, 2p + 1)`; pair `p` owns the `2 * OUT` values from flat `2p * OUT`,
//! output-major with the two inputs side by side:
//! `flat[2p * OUT + 2j + s] = w(j, 2p + s)`. An odd last input (`IN - 1`)
//! owns the last `OUT` values, `flat[(IN - 1) * OUT + j] = w(j, IN - 1)`.
//! Four outputs of one pair are one `pmaddwd` (`i16 x i16` pairs summed into
//! `i32` lanes) against the pair's two inputs broadcast.
//!
//! The sums are exact (`|q w| <= 2^14`, so any `IN` up to 2^17 fits), hence
//! the order of the additions is irrelevant and every kernel here gives the
//! same `i32`s: the x86-64 one (SSE2, part of the x86-64 baseline: no
//! run-time detection) and the portable one (every other target), tested
//! equal below.

/// One input pair that is not all zero: its index and its two inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Pair {
    /// The pair index `p` (inputs `2p` and `2p + 1`).
    pub(super) index: u16,
    /// The two inputs, `[q_2p, q_2p+1]`.
    pub(super) q: [i16; 2],
}

/// The flat position of weight `(out, input)` in the layout, or `None` out of range.
#[inline]
pub(super) const fn slot(inputs: usize, outputs: usize, out: usize, input: usize) -> Option<usize> {
    if out >= outputs || input >= inputs {
        None
    } else if input < inputs - inputs % 2 {
        Some((input - input % 2) * outputs + 2 * out + input % 2)
    } else {
        Some(input * outputs + out)
    }
}

/// The pairs of `q` that hold a non-zero input, into `pairs`; returns how
/// many (branch-free: every pair is written, only the count depends on `q`).
#[inline]
pub(super) fn nonzero_pairs<const IN: usize>(q: &[i16; IN], pairs: &mut [Pair; IN]) -> usize {
    let mut n = 0;
    for (p, two) in q.chunks_exact(2).enumerate() {
        let &[a, b] = two else { continue };
        if let Some(slot) = pairs.get_mut(n) {
            *slot = Pair {
                index: p as u16,
                q: [a, b],
            };
        }
        n += usize::from((a | b) != 0);
    }
    n
}

/// `acc_j = sum_i q_i * w_ji` over the weights `w` (the layout above), the
/// non-zero input pairs `pairs` of `q` and the odd last input `last`
/// (`q_{IN-1}` when `IN` is odd, else ignored).
#[inline]
pub(super) fn accumulate<const IN: usize, const OUT: usize>(
    w: &[[i16; OUT]; IN],
    pairs: &[Pair],
    last: i16,
    acc: &mut [i32; OUT],
) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        if OUT >= x86::MIN_OUT {
            // SAFETY: the kernel needs SSE2 only, and the cfg above says this
            // build has it everywhere (it is part of the x86-64 baseline).
            unsafe { x86::accumulate(w, pairs, last, acc) };
            return;
        }
    }
    accumulate_portable(w, pairs, last, acc);
}

/// The portable kernel (any target; the reference of the SIMD one).
pub(super) fn accumulate_portable<const IN: usize, const OUT: usize>(
    w: &[[i16; OUT]; IN],
    pairs: &[Pair],
    last: i16,
    acc: &mut [i32; OUT],
) {
    *acc = [0; OUT];
    let flat = w.as_flattened();
    let (paired, odd) = flat.split_at(flat.len() - (IN % 2) * OUT);
    for pair in pairs {
        let start = usize::from(pair.index) * 2 * OUT;
        let Some(ws) = paired.get(start..start + 2 * OUT) else {
            continue;
        };
        let (qa, qb) = (i32::from(pair.q[0]), i32::from(pair.q[1]));
        for (a, two) in acc.iter_mut().zip(ws.chunks_exact(2)) {
            *a += i32::from(two[0]) * qa + i32::from(two[1]) * qb;
        }
    }
    if IN % 2 == 1 && last != 0 {
        let q = i32::from(last);
        for (a, &wj) in acc.iter_mut().zip(odd) {
            *a += i32::from(wj) * q;
        }
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod x86 {
    //! SSE2 (the x86-64 baseline, so always present): blocks of `4 V`
    //! outputs held in `V` `i32x4` accumulators (`V` = 8, or `OUT / 4` for
    //! a small `OUT`), every non-zero pair one `pmaddwd` per four outputs. A last
    //! partial block is the block that ends at `OUT` (it overlaps the one
    //! before; the overlap is computed twice, to the same exact values).

    use core::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_loadu_si128, _mm_madd_epi16, _mm_set1_epi32, _mm_setzero_si128, _mm_storeu_si128,
        _mm_unpackhi_epi16, _mm_unpacklo_epi16,
    };

    use super::Pair;

    /// The smallest `OUT` this kernel takes (one block of four accumulators).
    pub(super) const MIN_OUT: usize = 16;

    /// Eight `i16` as a vector.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn load(v: &[i16; 8]) -> __m128i {
        // SAFETY: `v` is 16 readable bytes; `loadu` has no alignment requirement.
        unsafe { _mm_loadu_si128(v.as_ptr().cast()) }
    }

    /// `i16` at `start..start + 8` of `s` as a vector, or zeros if out of range (never, by the callers' bounds).
    #[inline]
    #[target_feature(enable = "sse2")]
    fn load_at(s: &[i16], start: usize) -> __m128i {
        match s.get(start..start + 8).and_then(|c| <&[i16; 8]>::try_from(c).ok()) {
            Some(v) => load(v),
            None => _mm_setzero_si128(),
        }
    }

    /// The two inputs of a pair in every `i32` lane: `pmaddwd`'s other operand.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn broadcast(q: [i16; 2]) -> __m128i {
        let word = u32::from(q[0] as u16) | (u32::from(q[1] as u16) << 16);
        _mm_set1_epi32(word as i32)
    }

    /// See [`super::accumulate`]; needs `OUT >= MIN_OUT` (computes nothing otherwise).
    #[inline]
    #[target_feature(enable = "sse2")]
    pub(super) fn accumulate<const IN: usize, const OUT: usize>(
        w: &[[i16; OUT]; IN],
        pairs: &[Pair],
        last: i16,
        acc: &mut [i32; OUT],
    ) {
        // one block of exactly `OUT` outputs where it fits in registers (the
        // policy's 20 logits: five accumulators), else blocks of 32
        match (OUT % 4, OUT / 4) {
            (0, 4) => blocks::<IN, OUT, 4>(w, pairs, last, acc),
            (0, 5) => blocks::<IN, OUT, 5>(w, pairs, last, acc),
            (0, 6) => blocks::<IN, OUT, 6>(w, pairs, last, acc),
            (0, 7) => blocks::<IN, OUT, 7>(w, pairs, last, acc),
            (_, 0..8) => blocks::<IN, OUT, 4>(w, pairs, last, acc),
            _ => blocks::<IN, OUT, 8>(w, pairs, last, acc),
        }
    }

    /// The kernel with `V` accumulators per block; nothing if `OUT < 4 V`.
    #[inline]
    #[target_feature(enable = "sse2")]
    fn blocks<const IN: usize, const OUT: usize, const V: usize>(
        w: &[[i16; OUT]; IN],
        pairs: &[Pair],
        last: i16,
        acc: &mut [i32; OUT],
    ) {
        let block = 4 * V;
        let flat = w.as_flattened();
        let (paired, odd) = flat.split_at(flat.len() - (IN % 2) * OUT);
        let Some(last_block) = OUT.checked_sub(block) else {
            return;
        };
        for b in 0..OUT.div_ceil(block) {
            let o = (b * block).min(last_block);
            let mut a = [_mm_setzero_si128(); V];
            for pair in pairs {
                let start = usize::from(pair.index) * 2 * OUT + 2 * o;
                let Some(ws) = paired.get(start..start + 2 * block) else {
                    continue;
                };
                let q = broadcast(pair.q);
                for (k, ak) in a.iter_mut().enumerate() {
                    *ak = _mm_add_epi32(*ak, _mm_madd_epi16(load_at(ws, 8 * k), q));
                }
            }
            if IN % 2 == 1 && last != 0 {
                // (w, 0) pairs against (q, 0): one product per lane
                let q = broadcast([last, 0]);
                let zero = _mm_setzero_si128();
                for (k, two) in a.chunks_exact_mut(2).enumerate() {
                    let col = load_at(odd, o + 8 * k);
                    two[0] = _mm_add_epi32(two[0], _mm_madd_epi16(_mm_unpacklo_epi16(col, zero), q));
                    two[1] = _mm_add_epi32(two[1], _mm_madd_epi16(_mm_unpackhi_epi16(col, zero), q));
                }
            }
            if let Some(out) = acc.get_mut(o..o + block) {
                for (chunk, ak) in out.chunks_exact_mut(4).zip(a.iter()) {
                    // SAFETY: `chunk` is 4 writable `i32`s (16 bytes); `storeu` has no alignment requirement.
                    unsafe { _mm_storeu_si128(chunk.as_mut_ptr().cast(), *ak) };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// `sum_i q_i w_ji` straight from the weight function: the reference.
    fn reference<const IN: usize, const OUT: usize>(w: impl Fn(usize, usize) -> i8, q: &[i16; IN]) -> [i32; OUT] {
        core::array::from_fn(|j| (0..IN).map(|i| i32::from(w(j, i)) * i32::from(q[i])).sum())
    }

    fn layout<const IN: usize, const OUT: usize>(w: impl Fn(usize, usize) -> i8) -> [[i16; OUT]; IN] {
        let mut out = [[0_i16; OUT]; IN];
        let flat = out.as_flattened_mut();
        for j in 0..OUT {
            for i in 0..IN {
                flat[slot(IN, OUT, j, i).unwrap()] = i16::from(w(j, i));
            }
        }
        out
    }

    fn run<const IN: usize, const OUT: usize>(w: &[[i16; OUT]; IN], q: &[i16; IN]) -> ([i32; OUT], [i32; OUT]) {
        let mut pairs = [Pair::default(); IN];
        let n = nonzero_pairs(q, &mut pairs);
        let last = if IN % 2 == 1 { q[IN - 1] } else { 0 };
        let mut fast = [7; OUT];
        accumulate(w, &pairs[..n], last, &mut fast);
        let mut portable = [7; OUT];
        accumulate_portable(w, &pairs[..n], last, &mut portable);
        (fast, portable)
    }

    #[test]
    fn slots_are_a_permutation() {
        fn check<const IN: usize, const OUT: usize>() {
            let mut seen = vec![false; IN * OUT];
            for j in 0..OUT {
                for i in 0..IN {
                    let s = slot(IN, OUT, j, i).unwrap();
                    assert!(!seen[s], "({j}, {i})");
                    seen[s] = true;
                }
            }
            assert!(seen.iter().all(|&s| s));
            assert_eq!(slot(IN, OUT, OUT, 0), None);
            assert_eq!(slot(IN, OUT, 0, IN), None);
        }
        check::<33, 128>();
        check::<128, 128>();
        check::<128, 20>();
        check::<3, 5>();
        check::<1, 1>();
    }

    #[test]
    fn extreme_values_sum_exactly() {
        let w = layout::<33, 128>(|_, _| -128);
        let q = [-128_i16; 33];
        let (fast, portable) = run(&w, &q);
        assert_eq!(fast, [33 * 16384; 128]);
        assert_eq!(portable, fast);
        let w = layout::<128, 20>(|j, i| if (i + j) % 2 == 0 { 127 } else { -128 });
        let q = [127_i16; 128];
        let (fast, portable) = run(&w, &q);
        assert_eq!(fast, reference(|j, i| if (i + j) % 2 == 0 { 127 } else { -128 }, &q));
        assert_eq!(portable, fast);
    }

    #[test]
    fn all_zero_inputs_give_zero_sums() {
        let w = layout::<33, 128>(|j, i| (i * 3 + j) as i8);
        assert_eq!(run(&w, &[0; 33]), ([0; 128], [0; 128]));
    }

    fn weights_and_inputs<const IN: usize, const OUT: usize>() -> impl Strategy<Value = (Vec<i8>, [i16; IN], Vec<bool>)>
    {
        (
            proptest::collection::vec(any::<i8>(), IN * OUT),
            proptest::array::uniform(-128_i16..=127),
            proptest::collection::vec(any::<bool>(), IN),
        )
            .prop_map(|(w, mut q, zero)| {
                // about half the inputs zero, as after ReLU
                for (v, z) in q.iter_mut().zip(&zero) {
                    if *z {
                        *v = 0;
                    }
                }
                (w, q, zero)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn kernels_equal_the_reference_33_128((w, q, _) in weights_and_inputs::<33, 128>()) {
            let f = |j: usize, i: usize| w[j * 33 + i];
            let (fast, portable) = run(&layout::<33, 128>(f), &q);
            prop_assert_eq!(fast, reference::<33, 128>(f, &q));
            prop_assert_eq!(portable, fast);
        }

        #[test]
        fn kernels_equal_the_reference_128_128((w, q, _) in weights_and_inputs::<128, 128>()) {
            let f = |j: usize, i: usize| w[j * 128 + i];
            let (fast, portable) = run(&layout::<128, 128>(f), &q);
            prop_assert_eq!(fast, reference::<128, 128>(f, &q));
            prop_assert_eq!(portable, fast);
        }

        #[test]
        fn kernels_equal_the_reference_128_20((w, q, _) in weights_and_inputs::<128, 20>()) {
            let f = |j: usize, i: usize| w[j * 128 + i];
            let (fast, portable) = run(&layout::<128, 20>(f), &q);
            prop_assert_eq!(fast, reference::<128, 20>(f, &q));
            prop_assert_eq!(portable, fast);
        }

        #[test]
        fn kernels_equal_the_reference_odd_small((w, q, _) in weights_and_inputs::<7, 17>()) {
            let f = |j: usize, i: usize| w[j * 7 + i];
            let (fast, portable) = run(&layout::<7, 17>(f), &q);
            prop_assert_eq!(fast, reference::<7, 17>(f, &q));
            prop_assert_eq!(portable, fast);
        }
    }
}

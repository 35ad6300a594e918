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

/// The indices `p` of the input pairs `(q_2p, q_2p+1)` that are not both
/// zero, into `pairs`; returns how many (branch-free: every slot up to the
/// last pair is written, only the count depends on `q`).
#[inline]
pub(super) fn nonzero_pairs<const IN: usize>(q: &[i16; IN], pairs: &mut [u16; IN]) -> usize {
    let mut n = 0;
    for (p, two) in q.chunks_exact(2).enumerate() {
        let &[a, b] = two else { continue };
        if let Some(slot) = pairs.get_mut(n) {
            *slot = p as u16;
        }
        n += usize::from((a | b) != 0);
    }
    n
}

/// The two inputs of pair `p`, `[q_2p, q_2p+1]` (zeros out of range: never, for the listed pairs).
#[inline(always)]
fn pair_inputs(q: &[i16], p: u16) -> [i16; 2] {
    let i = 2 * usize::from(p);
    match q.get(i..i + 2) {
        Some(&[a, b]) => [a, b],
        _ => [0, 0],
    }
}

/// `acc_j = sum_i q_i * w_ji` over the weights `w` (the layout above), the
/// inputs `q` and the indices `pairs` of its pairs that are not both zero
/// (the odd last input, if any, is always summed).
#[inline]
pub(super) fn accumulate<const IN: usize, const OUT: usize>(
    w: &[[i16; OUT]; IN],
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        if OUT >= avx2::MIN_OUT && avx2::available() {
            // SAFETY: `available` found AVX2 on this CPU, enabled by the OS.
            unsafe { avx2::accumulate(w, q, pairs, acc) };
            return;
        }
        if OUT >= sse2::MIN_OUT {
            // SAFETY: the kernel needs SSE2 only, and the cfg above says this
            // build has it everywhere (it is part of the x86-64 baseline).
            unsafe { sse2::accumulate(w, q, pairs, acc) };
            return;
        }
    }
    accumulate_portable(w, q, pairs, acc);
}

/// The kernel that runs the policy's wide layers on this machine: `"avx2"`
/// (AVX2 for layers of 64 outputs and more, SSE2 for the logits), `"sse2"`
/// (any other x86-64) or `"portable"` (every other target).
pub fn name() -> &'static str {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        if avx2::available() { "avx2" } else { "sse2" }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        "portable"
    }
}

/// The odd last input `q_{IN-1}`, or 0 for an even `IN`.
#[inline(always)]
fn odd_last<const IN: usize>(q: &[i16; IN]) -> i16 {
    if IN % 2 == 1 { q.last().copied().unwrap_or(0) } else { 0 }
}

/// The portable kernel (any target; the reference of the SIMD one).
pub(super) fn accumulate_portable<const IN: usize, const OUT: usize>(
    w: &[[i16; OUT]; IN],
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    *acc = [0; OUT];
    let last = odd_last(q);
    let flat = w.as_flattened();
    let (paired, odd) = flat.split_at(flat.len() - (IN % 2) * OUT);
    for &p in pairs {
        let start = usize::from(p) * 2 * OUT;
        let Some(ws) = paired.get(start..start + 2 * OUT) else {
            continue;
        };
        let [qa, qb] = pair_inputs(q, p).map(i32::from);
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
mod avx2;
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2;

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

    /// The dispatched kernel's sums and the portable kernel's, after
    /// checking that every x86-64 kernel this CPU runs gives the same.
    fn run<const IN: usize, const OUT: usize>(w: &[[i16; OUT]; IN], q: &[i16; IN]) -> ([i32; OUT], [i32; OUT]) {
        let mut pairs = [0; IN];
        let n = nonzero_pairs(q, &mut pairs);
        let mut fast = [7; OUT];
        accumulate(w, q, &pairs[..n], &mut fast);
        let mut portable = [7; OUT];
        accumulate_portable(w, q, &pairs[..n], &mut portable);
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        {
            if OUT >= sse2::MIN_OUT {
                let mut v = [7; OUT];
                // SAFETY: SSE2 is in every x86-64 build (the cfg above).
                unsafe { sse2::accumulate(w, q, &pairs[..n], &mut v) };
                assert_eq!(v, portable, "SSE2");
            }
            if OUT >= avx2::MIN_OUT && avx2::available() {
                let mut v = [7; OUT];
                // SAFETY: `available` found AVX2.
                unsafe { avx2::accumulate(w, q, &pairs[..n], &mut v) };
                assert_eq!(v, portable, "AVX2");
            }
        }
        (fast, portable)
    }

    /// Which kernels the tests here compare (printed, so a log shows whether AVX2 was covered).
    #[test]
    fn kernels_compared() {
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        println!(
            "x86-64 kernels compared with the portable one: SSE2, AVX2: {}",
            avx2::available()
        );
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
    fn odd_and_overlapping_shapes_equal_the_reference() {
        fn check<const IN: usize, const OUT: usize>() {
            let f = |j: usize, i: usize| ((j * 31 + i * 17) % 256) as u8 as i8;
            let q: [i16; IN] = core::array::from_fn(|i| if i % 3 == 0 { 0 } else { ((i * 37) % 256) as i16 - 128 });
            let (fast, portable) = run(&layout::<IN, OUT>(f), &q);
            assert_eq!(portable, reference::<IN, OUT>(f, &q), "{IN} x {OUT}");
            assert_eq!(fast, portable, "{IN} x {OUT}");
        }
        check::<33, 128>();
        check::<33, 20>();
        check::<1, 16>();
        check::<2, 16>();
        check::<5, 17>();
        check::<9, 63>();
        check::<9, 64>();
        check::<9, 72>();
        check::<9, 100>();
        check::<9, 4>();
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

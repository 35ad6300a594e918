//! The SSE2 kernel (the x86-64 baseline, so always present): blocks of `4 V`
//! outputs held in `V` `i32x4` accumulators (`V` = 8, or `OUT / 4` for
//! a small `OUT`), every non-zero pair one `pmaddwd` per four outputs. A last
//! partial block is the block that ends at `OUT` (it overlaps the one
//! before; the overlap is computed twice, to the same exact values).

use core::arch::x86_64::{
    __m128i, _mm_add_epi32, _mm_loadu_si128, _mm_madd_epi16, _mm_set_epi32, _mm_set1_epi32, _mm_setzero_si128,
    _mm_storeu_si128,
};

use super::{odd_last, pair_inputs};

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

/// The four `i16` at `start` of `s` in the low halves of four `i32` lanes (zeros if out of range: never).
#[inline]
#[target_feature(enable = "sse2")]
fn four_at(s: &[i16], start: usize) -> __m128i {
    match s.get(start..start + 4) {
        Some(&[a, b, c, d]) => _mm_set_epi32(i32::from(d), i32::from(c), i32::from(b), i32::from(a)),
        _ => _mm_setzero_si128(),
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
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    // one block of exactly `OUT` outputs where it fits in registers (the
    // policy's 20 logits: five accumulators), else blocks of 32
    match (OUT % 4, OUT / 4) {
        (0, 4) => blocks::<IN, OUT, 4>(w, q, pairs, acc),
        (0, 5) => blocks::<IN, OUT, 5>(w, q, pairs, acc),
        (0, 6) => blocks::<IN, OUT, 6>(w, q, pairs, acc),
        (0, 7) => blocks::<IN, OUT, 7>(w, q, pairs, acc),
        (_, 0..8) => blocks::<IN, OUT, 4>(w, q, pairs, acc),
        _ => blocks::<IN, OUT, 8>(w, q, pairs, acc),
    }
}

/// The kernel with `V` accumulators per block; nothing if `OUT < 4 V`.
#[inline]
#[target_feature(enable = "sse2")]
fn blocks<const IN: usize, const OUT: usize, const V: usize>(
    w: &[[i16; OUT]; IN],
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    let block = 4 * V;
    let last = odd_last(q);
    let flat = w.as_flattened();
    let (paired, odd) = flat.split_at(flat.len() - (IN % 2) * OUT);
    let Some(last_block) = OUT.checked_sub(block) else {
        return;
    };
    for b in 0..OUT.div_ceil(block) {
        let o = (b * block).min(last_block);
        let mut a = [_mm_setzero_si128(); V];
        for &p in pairs {
            let start = usize::from(p) * 2 * OUT + 2 * o;
            let Some(ws) = paired.get(start..start + 2 * block) else {
                continue;
            };
            let qp = broadcast(pair_inputs(q, p));
            for (k, ak) in a.iter_mut().enumerate() {
                *ak = _mm_add_epi32(*ak, _mm_madd_epi16(load_at(ws, 8 * k), qp));
            }
        }
        if IN % 2 == 1 && last != 0 {
            // lanes (w_j, ignored) against (q, 0): one product per lane
            let ql = broadcast([last, 0]);
            for (k, ak) in a.iter_mut().enumerate() {
                *ak = _mm_add_epi32(*ak, _mm_madd_epi16(four_at(odd, o + 4 * k), ql));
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

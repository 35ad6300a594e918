//! The AVX2 kernel, used when the CPU has AVX2 and the OS saves its
//! registers (found once at run time with CPUID and XGETBV, no `std`
//! needed): the SSE2 kernel at twice the width, blocks of `8 V` outputs in
//! `V` = 8 `i32x8` accumulators (a last partial block overlaps the one
//! before, computed twice to the same exact values). Every non-zero pair is one `vpmaddwd` per eight outputs.

use core::arch::x86_64::{
    __cpuid, __cpuid_count, __m256i, _mm_loadu_si128, _mm256_add_epi32, _mm256_cvtepi16_epi32, _mm256_loadu_si256,
    _mm256_madd_epi16, _mm256_mullo_epi32, _mm256_set1_epi32, _mm256_setzero_si256, _mm256_storeu_si256, _xgetbv,
};
use core::sync::atomic::{AtomicU8, Ordering};

use super::{odd_last, pair_inputs};

/// The smallest `OUT` this kernel takes: one block of eight accumulators
/// (for fewer outputs the SSE2 kernel's single exact block measured faster
/// than two overlapping blocks of two here).
pub(super) const MIN_OUT: usize = 64;

/// Whether this CPU runs AVX2 code (detected on the first call, then cached).
#[inline]
pub(super) fn available() -> bool {
    /// 0 not yet known, 1 no, 2 yes.
    static STATE: AtomicU8 = AtomicU8::new(0);
    match STATE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let yes = detect();
            STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
            yes
        }
    }
}

/// CPUID's AVX2 bit, and the OS saving the `ymm` state (OSXSAVE, AVX, and
/// XCR0's SSE and AVX bits), as Intel's manual (vol. 1, 14.3) prescribes.
#[cold]
fn detect() -> bool {
    const OSXSAVE: u32 = 1 << 27;
    const AVX: u32 = 1 << 28;
    const AVX2_EBX: u32 = 1 << 5;
    const XCR0_SSE_AVX: u64 = 0b110;
    let max_leaf = __cpuid(0).eax;
    let leaf1 = __cpuid(1);
    if max_leaf < 7 || leaf1.ecx & (OSXSAVE | AVX) != (OSXSAVE | AVX) {
        return false;
    }
    // SAFETY: OSXSAVE says XGETBV is enabled.
    let xcr0 = unsafe { xcr0() };
    let leaf7 = __cpuid_count(7, 0);
    xcr0 & XCR0_SSE_AVX == XCR0_SSE_AVX && leaf7.ebx & AVX2_EBX != 0
}

/// XCR0, the OS-enabled state components.
#[target_feature(enable = "xsave")]
fn xcr0() -> u64 {
    // SAFETY: the caller checked OSXSAVE (XGETBV usable); register 0 always exists.
    unsafe { _xgetbv(0) }
}

/// Sixteen `i16` as a vector.
#[inline]
#[target_feature(enable = "avx2")]
fn load(v: &[i16; 16]) -> __m256i {
    // SAFETY: `v` is 32 readable bytes; `loadu` has no alignment requirement.
    unsafe { _mm256_loadu_si256(v.as_ptr().cast()) }
}

/// `i16` at `start..start + 16` of `s` as a vector, or zeros if out of range (never, by the callers' bounds).
#[inline]
#[target_feature(enable = "avx2")]
fn load_at(s: &[i16], start: usize) -> __m256i {
    match s.get(start..start + 16).and_then(|c| <&[i16; 16]>::try_from(c).ok()) {
        Some(v) => load(v),
        None => _mm256_setzero_si256(),
    }
}

/// Eight `i16` at `start` of `s`, sign-extended to `i32` lanes (zeros if out of range, never).
#[inline]
#[target_feature(enable = "avx2")]
fn load_widened_at(s: &[i16], start: usize) -> __m256i {
    match s.get(start..start + 8).and_then(|c| <&[i16; 8]>::try_from(c).ok()) {
        // SAFETY: `v` is 16 readable bytes; `loadu` has no alignment requirement.
        Some(v) => _mm256_cvtepi16_epi32(unsafe { _mm_loadu_si128(v.as_ptr().cast()) }),
        None => _mm256_setzero_si256(),
    }
}

/// The two inputs of a pair in every `i32` lane: `vpmaddwd`'s other operand.
#[inline]
#[target_feature(enable = "avx2")]
fn broadcast(q: [i16; 2]) -> __m256i {
    let word = u32::from(q[0] as u16) | (u32::from(q[1] as u16) << 16);
    _mm256_set1_epi32(word as i32)
}

/// See [`super::accumulate`]; needs `OUT >= MIN_OUT` (computes nothing
/// otherwise). Callers make sure of AVX2 with [`available`].
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn accumulate<const IN: usize, const OUT: usize>(
    w: &[[i16; OUT]; IN],
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    blocks::<IN, OUT, 8>(w, q, pairs, acc);
}

/// The kernel with `V` accumulators per block; nothing if `OUT < 8 V`.
#[inline]
#[target_feature(enable = "avx2")]
fn blocks<const IN: usize, const OUT: usize, const V: usize>(
    w: &[[i16; OUT]; IN],
    q: &[i16; IN],
    pairs: &[u16],
    acc: &mut [i32; OUT],
) {
    let block = 8 * V;
    let last = odd_last(q);
    let flat = w.as_flattened();
    let (paired, odd) = flat.split_at(flat.len() - (IN % 2) * OUT);
    let Some(last_block) = OUT.checked_sub(block) else {
        return;
    };
    for b in 0..OUT.div_ceil(block) {
        let o = (b * block).min(last_block);
        let mut a = [_mm256_setzero_si256(); V];
        for &p in pairs {
            let start = usize::from(p) * 2 * OUT + 2 * o;
            let Some(ws) = paired.get(start..start + 2 * block) else {
                continue;
            };
            let qp = broadcast(pair_inputs(q, p));
            for (k, ak) in a.iter_mut().enumerate() {
                *ak = _mm256_add_epi32(*ak, _mm256_madd_epi16(load_at(ws, 16 * k), qp));
            }
        }
        if IN % 2 == 1 && last != 0 {
            let ql = _mm256_set1_epi32(i32::from(last));
            for (k, ak) in a.iter_mut().enumerate() {
                *ak = _mm256_add_epi32(*ak, _mm256_mullo_epi32(load_widened_at(odd, o + 8 * k), ql));
            }
        }
        if let Some(out) = acc.get_mut(o..o + block) {
            for (chunk, ak) in out.chunks_exact_mut(8).zip(a.iter()) {
                // SAFETY: `chunk` is 8 writable `i32`s (32 bytes); `storeu` has no alignment requirement.
                unsafe { _mm256_storeu_si256(chunk.as_mut_ptr().cast(), *ak) };
            }
        }
    }
}

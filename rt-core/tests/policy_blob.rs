//! The policy blob: round trip, and every kind of damage refused with its
//! own error, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use proptest::prelude::*;
use twinarm_rt_core::policy::{BLOB_MAX_BYTES, BLOB_VERSION, BlobError, Int8Policy, crc32};
use twinarm_shared::{ACT_DIM, HIDDEN};

fn sample_policy() -> Int8Policy {
    let mut p = Int8Policy::ZERO;
    p.l1.set_weights(|j, i| ((i * 7 + j * 3) % 255) as i8);
    p.l1.input_scale = 0.01;
    p.l2.input_scale = 0.02;
    p.l3.input_scale = 0.03;
    p.l1.out_scale = [1e-4; HIDDEN];
    p.l2.out_scale = [2e-4; HIDDEN];
    p.l3.out_scale = [3e-4; ACT_DIM];
    p.l3.bias[0] = -0.25;
    p.obs_inv_scale[2] = 150.0;
    p.obs_inv_scale[30] = 12.5;
    p.obs_offset[8] = 0.12;
    p.obs_offset[33] = -0.375;
    p
}

fn blob() -> Vec<u8> {
    let mut buf = vec![0_u8; BLOB_MAX_BYTES];
    let n = sample_policy().encode(&mut buf).unwrap();
    buf.truncate(n);
    buf
}

#[test]
fn blob_round_trips() {
    let p = Int8Policy::from_blob(&blob()).unwrap();
    assert_eq!(p, sample_policy());
    assert_eq!(p.obs_offset[8], 0.12);
    assert_eq!(p.obs_offset[33], -0.375);
}

#[test]
fn trailing_bytes_are_refused() {
    let mut b = blob();
    b.push(0);
    assert_eq!(Int8Policy::from_blob(&b), Err(BlobError::TrailingBytes(1)));
}

#[test]
fn truncated_blob_is_refused() {
    let b = blob();
    for n in [0, 3, 5, 100, b.len() - 1] {
        assert_eq!(Int8Policy::from_blob(&b[..n]), Err(BlobError::Truncated), "{n} bytes");
    }
}

#[test]
fn bad_magic_and_version_are_refused() {
    let mut b = blob();
    b[0] = b'X';
    assert_eq!(Int8Policy::from_blob(&b), Err(BlobError::BadMagic));
    let mut b = blob();
    b[4] = (BLOB_VERSION + 1) as u8;
    assert_eq!(
        Int8Policy::from_blob(&b),
        Err(BlobError::UnsupportedVersion(BLOB_VERSION + 1))
    );
}

#[test]
fn a_version_1_blob_of_one_input_scale_is_refused_with_a_clear_error() {
    let mut b = blob();
    b[4] = 1;
    let e = Int8Policy::from_blob(&b).unwrap_err();
    assert_eq!(e, BlobError::UnsupportedVersion(1));
    assert_eq!(
        e.to_string(),
        format!("policy blob format version 1 is not supported (expected {BLOB_VERSION})")
    );
}

#[test]
fn a_version_2_blob_without_offsets_is_refused_with_a_clear_error() {
    assert_eq!(BLOB_VERSION, 3);
    let mut b = blob();
    b[4] = 2;
    let e = Int8Policy::from_blob(&b).unwrap_err();
    assert_eq!(e, BlobError::UnsupportedVersion(2));
    assert_eq!(
        e.to_string(),
        "policy blob format version 2 is not supported (expected 3)"
    );
}

#[test]
fn a_non_finite_observation_offset_is_refused() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut p = sample_policy();
        p.obs_offset[12] = bad;
        let mut buf = vec![0_u8; BLOB_MAX_BYTES];
        let n = p.encode(&mut buf).unwrap();
        let mut target = Int8Policy::ZERO;
        let e = target.decode_into(&buf[..n]).unwrap_err();
        assert_eq!(e, BlobError::NonFiniteObsOffset(12), "{bad}");
        assert_eq!(
            e.to_string(),
            "policy blob observation entry 12 has an offset that is not finite"
        );
        assert_eq!(target, Int8Policy::ZERO);
    }
}

#[test]
fn a_bad_observation_multiplier_is_refused() {
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let mut p = sample_policy();
        p.obs_inv_scale[5] = bad;
        let mut buf = vec![0_u8; BLOB_MAX_BYTES];
        let n = p.encode(&mut buf).unwrap();
        let mut target = Int8Policy::ZERO;
        assert_eq!(target.decode_into(&buf[..n]), Err(BlobError::BadObsScale(5)), "{bad}");
        assert_eq!(target, Int8Policy::ZERO);
    }
}

#[test]
fn flipped_payload_bit_fails_the_checksum() {
    let mut b = blob();
    let mid = b.len() / 2;
    b[mid] ^= 0x10;
    assert_eq!(Int8Policy::from_blob(&b), Err(BlobError::BadChecksum));
}

#[test]
fn a_bad_scale_is_refused_and_leaves_the_target_unchanged() {
    let mut p = sample_policy();
    p.l2.input_scale = 0.0;
    let mut buf = vec![0_u8; BLOB_MAX_BYTES];
    let n = p.encode(&mut buf).unwrap();
    let mut target = Int8Policy::ZERO;
    assert_eq!(target.decode_into(&buf[..n]), Err(BlobError::BadScale(1)));
    assert_eq!(target, Int8Policy::ZERO);
    p.l2.input_scale = 1.0;
    p.l3.bias[3] = f32::NAN;
    let n = p.encode(&mut buf).unwrap();
    assert_eq!(target.decode_into(&buf[..n]), Err(BlobError::NonFiniteBias(2)));
}

#[test]
fn wrong_dimensions_with_a_valid_checksum_are_refused() {
    // rewrite the payload's obs_dim (its first byte: 33 as a varint) and fix the CRC
    let b = blob();
    let payload_start = 4 + 1 + 3; // magic, version 1, 3-byte length prefix
    let mut b2 = b;
    b2[payload_start] = 34;
    // recompute the CRC over the payload, re-encoding its varint at the end
    let (payload_len, tail) = {
        let mut end = b2.len();
        // the CRC varint is the last 1..=5 bytes; find its start: bytes with the high bit set continue
        let mut start = end - 1;
        while start > payload_start && b2[start - 1] & 0x80 != 0 {
            start -= 1;
        }
        end = start;
        (end - payload_start, end)
    };
    let crc = crc32(&b2[payload_start..payload_start + payload_len]);
    b2.truncate(tail);
    let mut v = crc;
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            b2.push(byte);
            break;
        }
        b2.push(byte | 0x80);
    }
    assert_eq!(Int8Policy::from_blob(&b2), Err(BlobError::WrongDims(255)));
}

proptest! {
    #[test]
    fn damaged_blobs_never_panic(pos in 0_usize..30_000, byte in any::<u8>(), cut in 0_usize..30_000) {
        let mut b = blob();
        let pos = pos % b.len();
        b[pos] = byte;
        b.truncate(cut.min(b.len()));
        let _ = Int8Policy::from_blob(&b);
    }
}

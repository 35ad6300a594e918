//! The compact policy blob the host hands the core: postcard, versioned,
//! checksummed (CRC-32), decoded without allocation.
//!
//! Layout (postcard): `magic [u8; 4]`, `version u16`, `payload bytes`,
//! `crc32 u32` (CRC-32/ISO-HDLC of the payload). The payload (postcard):
//! `obs_dim u16`, `hidden u16`, `act_dim u16`, `obs_inv_scale bytes` (the
//! per-entry input multipliers, `OBS_DIM` f32 little-endian, finite and > 0;
//! since version 2, which a version-1 blob of one input scale is refused by),
//! `obs_offset bytes` (the per-entry offsets subtracted before the
//! multipliers, `OBS_DIM` f32 little-endian, finite; since version 3, which
//! a version-2 blob without them is refused by), then per layer `in_dim u16`,
//! `out_dim u16`, `input_scale f32`, `weights bytes` (int8, out x in
//! row-major), `out_scale bytes` and `bias bytes` (f32 little-endian each).

use core::fmt;

use serde::{Deserialize, Serialize, Serializer, ser::SerializeTuple};
use twinarm_shared::{ACT_DIM, HIDDEN, OBS_DIM};

use super::network::{Int8Layer, Int8Policy};

/// First four bytes of every blob.
pub const BLOB_MAGIC: [u8; 4] = *b"TWPB";
/// The blob format version this core reads and writes.
pub const BLOB_VERSION: u16 = 3;
/// Largest blob of the policy network, bytes (weights, floats, framing).
pub const BLOB_MAX_BYTES: usize =
    (OBS_DIM * HIDDEN + HIDDEN * HIDDEN + HIDDEN * ACT_DIM) + 8 * (HIDDEN + HIDDEN + ACT_DIM) + 8 * OBS_DIM + 128;
/// Room left before the payload while encoding (magic, version, length prefix).
const HEAD_MAX: usize = 4 + 3 + 5;

/// Why a blob was refused or could not be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlobError {
    /// The bytes end before the blob does.
    Truncated,
    /// The bytes are not a blob's encoding (a bad length or field).
    Malformed,
    /// The first four bytes are not [`BLOB_MAGIC`].
    BadMagic,
    /// The blob's format version is not [`BLOB_VERSION`].
    UnsupportedVersion(u16),
    /// Bytes follow the blob's end (how many; saturated at `u32::MAX`).
    TrailingBytes(u32),
    /// The payload's CRC-32 does not match the stored one.
    BadChecksum,
    /// The network's dimensions are not `OBS_DIM -> HIDDEN -> HIDDEN -> ACT_DIM`
    /// (layer index 0-based, or 255 for the header's dimensions).
    WrongDims(u8),
    /// A layer's input scale or output scale is not finite and positive (layer index).
    BadScale(u8),
    /// A layer's bias holds NaN or infinity (layer index).
    NonFiniteBias(u8),
    /// An observation entry's input multiplier is not finite and positive (the entry's index).
    BadObsScale(u8),
    /// An observation entry's offset holds NaN or infinity (the entry's index).
    NonFiniteObsOffset(u8),
    /// The output buffer is smaller than the blob.
    BufferTooSmall,
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated => write!(f, "policy blob is truncated"),
            Self::Malformed => write!(f, "policy blob is malformed"),
            Self::BadMagic => write!(f, "not a policy blob (bad magic bytes)"),
            Self::UnsupportedVersion(v) => {
                write!(
                    f,
                    "policy blob format version {v} is not supported (expected {BLOB_VERSION})"
                )
            }
            Self::TrailingBytes(n) => write!(f, "policy blob is followed by {n} trailing bytes"),
            Self::BadChecksum => write!(f, "policy blob checksum mismatch (corrupt payload)"),
            Self::WrongDims(255) => write!(
                f,
                "policy blob network dimensions differ from {OBS_DIM}/{HIDDEN}/{ACT_DIM}"
            ),
            Self::WrongDims(l) => write!(f, "policy blob layer {l} has the wrong dimensions"),
            Self::BadScale(l) => write!(f, "policy blob layer {l} has a scale that is not finite and positive"),
            Self::NonFiniteBias(l) => write!(f, "policy blob layer {l} has a non-finite bias"),
            Self::BadObsScale(i) => write!(
                f,
                "policy blob observation entry {i} has an input multiplier that is not finite and positive"
            ),
            Self::NonFiniteObsOffset(i) => {
                write!(f, "policy blob observation entry {i} has an offset that is not finite")
            }
            Self::BufferTooSmall => write!(f, "policy blob buffer is too small"),
        }
    }
}

impl core::error::Error for BlobError {}

fn from_postcard(e: postcard::Error) -> BlobError {
    match e {
        postcard::Error::DeserializeUnexpectedEnd => BlobError::Truncated,
        postcard::Error::SerializeBufferFull => BlobError::BufferTooSmall,
        _ => BlobError::Malformed,
    }
}

/// CRC-32/ISO-HDLC (the zlib and PNG CRC), table-driven.
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0_u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    let mut crc = !0_u32;
    for &b in bytes {
        crc = TABLE[((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}

#[derive(Deserialize)]
struct Head {
    magic: [u8; 4],
    version: u16,
}

#[derive(Deserialize)]
struct Frame<'a> {
    _magic: [u8; 4],
    _version: u16,
    payload: &'a [u8],
    crc32: u32,
}

#[derive(Deserialize)]
struct LayerIn<'a> {
    in_dim: u16,
    out_dim: u16,
    input_scale: f32,
    weights: &'a [u8],
    out_scale: &'a [u8],
    bias: &'a [u8],
}

#[derive(Deserialize)]
struct NetworkIn<'a> {
    obs_dim: u16,
    hidden: u16,
    act_dim: u16,
    obs_inv_scale: &'a [u8],
    obs_offset: &'a [u8],
    #[serde(borrow)]
    layers: [LayerIn<'a>; 3],
}

/// A byte sequence as postcard writes `&[u8]`: length, then the bytes.
struct Bytes<I>(usize, I);

impl<I: Iterator<Item = u8> + Clone> Serialize for Bytes<I> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.0))?;
        for b in self.1.clone() {
            seq.serialize_element(&b)?;
        }
        seq.end()
    }
}

struct LayerOut<'a, const IN: usize, const OUT: usize>(&'a Int8Layer<IN, OUT>);

impl<const IN: usize, const OUT: usize> Serialize for LayerOut<'_, IN, OUT> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let l = self.0;
        let mut t = s.serialize_tuple(6)?;
        t.serialize_element(&(IN as u16))?;
        t.serialize_element(&(OUT as u16))?;
        t.serialize_element(&l.input_scale)?;
        t.serialize_element(&Bytes(IN * OUT, l.weights_row_major().map(|w| w as u8)))?;
        t.serialize_element(&le_bytes(&l.out_scale))?;
        t.serialize_element(&le_bytes(&l.bias))?;
        t.end()
    }
}

/// `xs` as postcard bytes, each f32 little-endian.
fn le_bytes(xs: &[f32]) -> Bytes<impl Iterator<Item = u8> + Clone + '_> {
    Bytes(4 * xs.len(), xs.iter().flat_map(|v| v.to_le_bytes()))
}

/// Checks one layer's wire form against `IN` x `OUT`; the layer index names it in errors.
fn check_layer<const IN: usize, const OUT: usize>(l: &LayerIn<'_>, index: u8) -> Result<(), BlobError> {
    if usize::from(l.in_dim) != IN
        || usize::from(l.out_dim) != OUT
        || l.weights.len() != IN * OUT
        || l.out_scale.len() != 4 * OUT
        || l.bias.len() != 4 * OUT
    {
        return Err(BlobError::WrongDims(index));
    }
    let positive = |v: f32| v.is_finite() && v > 0.0;
    if !positive(l.input_scale) || !le_floats(l.out_scale).all(positive) {
        return Err(BlobError::BadScale(index));
    }
    if !le_floats(l.bias).all(f32::is_finite) {
        return Err(BlobError::NonFiniteBias(index));
    }
    Ok(())
}

fn le_floats(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// Copies a checked wire layer into `out`.
fn fill_layer<const IN: usize, const OUT: usize>(l: &LayerIn<'_>, out: &mut Int8Layer<IN, OUT>) {
    out.input_scale = l.input_scale;
    // `check_layer` made sure there are `IN * OUT` weights, row-major
    out.set_weights(|j, i| l.weights.get(j * IN + i).map_or(0, |&b| b as i8));
    for (s, v) in out.out_scale.iter_mut().zip(le_floats(l.out_scale)) {
        *s = v;
    }
    for (s, v) in out.bias.iter_mut().zip(le_floats(l.bias)) {
        *s = v;
    }
}

impl Int8Policy {
    /// Decodes a blob into `self`, checking magic, version, trailing bytes,
    /// checksum, dimensions and parameters, in that order. On error `self`
    /// is unchanged. Allocation-free; work bounded by the blob's length.
    pub fn decode_into(&mut self, bytes: &[u8]) -> Result<(), BlobError> {
        let (head, _) = postcard::take_from_bytes::<Head>(bytes).map_err(from_postcard)?;
        if head.magic != BLOB_MAGIC {
            return Err(BlobError::BadMagic);
        }
        if head.version != BLOB_VERSION {
            return Err(BlobError::UnsupportedVersion(head.version));
        }
        let (frame, rest) = postcard::take_from_bytes::<Frame<'_>>(bytes).map_err(from_postcard)?;
        if !rest.is_empty() {
            return Err(BlobError::TrailingBytes(u32::try_from(rest.len()).unwrap_or(u32::MAX)));
        }
        if crc32(frame.payload) != frame.crc32 {
            return Err(BlobError::BadChecksum);
        }
        let (net, rest) = postcard::take_from_bytes::<NetworkIn<'_>>(frame.payload).map_err(from_postcard)?;
        if !rest.is_empty() {
            return Err(BlobError::Malformed);
        }
        if usize::from(net.obs_dim) != OBS_DIM
            || usize::from(net.hidden) != HIDDEN
            || usize::from(net.act_dim) != ACT_DIM
        {
            return Err(BlobError::WrongDims(255));
        }
        if net.obs_inv_scale.len() != 4 * OBS_DIM || net.obs_offset.len() != 4 * OBS_DIM {
            return Err(BlobError::WrongDims(255));
        }
        if let Some(i) = le_floats(net.obs_inv_scale).position(|v| !(v.is_finite() && v > 0.0)) {
            return Err(BlobError::BadObsScale(u8::try_from(i).unwrap_or(u8::MAX)));
        }
        if let Some(i) = le_floats(net.obs_offset).position(|v| !v.is_finite()) {
            return Err(BlobError::NonFiniteObsOffset(u8::try_from(i).unwrap_or(u8::MAX)));
        }
        let [a, b, c] = &net.layers;
        check_layer::<OBS_DIM, HIDDEN>(a, 0)?;
        check_layer::<HIDDEN, HIDDEN>(b, 1)?;
        check_layer::<HIDDEN, ACT_DIM>(c, 2)?;
        for (s, v) in self.obs_inv_scale.iter_mut().zip(le_floats(net.obs_inv_scale)) {
            *s = v;
        }
        for (s, v) in self.obs_offset.iter_mut().zip(le_floats(net.obs_offset)) {
            *s = v;
        }
        fill_layer(a, &mut self.l1);
        fill_layer(b, &mut self.l2);
        fill_layer(c, &mut self.l3);
        Ok(())
    }

    /// Decodes a blob into a new network (about 48 kB: on a small stack,
    /// prefer [`Int8Policy::decode_into`] a static).
    pub fn from_blob(bytes: &[u8]) -> Result<Self, BlobError> {
        let mut p = Self::ZERO;
        p.decode_into(bytes)?;
        Ok(p)
    }

    /// Encodes `self` as a blob into `buf` (at least [`BLOB_MAX_BYTES`]),
    /// returning its length. Allocation-free.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, BlobError> {
        let net = (
            OBS_DIM as u16,
            HIDDEN as u16,
            ACT_DIM as u16,
            le_bytes(&self.obs_inv_scale),
            le_bytes(&self.obs_offset),
            LayerOut(&self.l1),
            LayerOut(&self.l2),
            LayerOut(&self.l3),
        );
        let body = buf.get_mut(HEAD_MAX..).ok_or(BlobError::BufferTooSmall)?;
        let n = postcard::to_slice(&net, body).map_err(from_postcard)?.len();
        let crc = crc32(&buf[HEAD_MAX..HEAD_MAX + n]);
        let mut head = [0_u8; HEAD_MAX];
        let len_prefix = u32::try_from(n).map_err(|_| BlobError::BufferTooSmall)?;
        let h = postcard::to_slice(&(BLOB_MAGIC, BLOB_VERSION, len_prefix), &mut head)
            .map_err(from_postcard)?
            .len();
        buf.copy_within(HEAD_MAX..HEAD_MAX + n, h);
        buf[..h].copy_from_slice(&head[..h]);
        let tail = buf.get_mut(h + n..).ok_or(BlobError::BufferTooSmall)?;
        let c = postcard::to_slice(&crc, tail).map_err(from_postcard)?.len();
        Ok(h + n + c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_of_the_check_string() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn zero_network_round_trips_through_a_blob() {
        let mut p = Int8Policy::ZERO;
        assert!(p.l1.set_weight(3, 5, -7));
        p.l2.out_scale = [0.5; HIDDEN];
        p.l1.out_scale = [0.25; HIDDEN];
        p.l3.out_scale = [2.0; ACT_DIM];
        p.l3.bias[19] = -1.5;
        p.obs_inv_scale[7] = 250.0;
        p.obs_offset[8] = 0.125;
        let mut buf = [0_u8; BLOB_MAX_BYTES];
        let n = p.encode(&mut buf).unwrap();
        assert_eq!(Int8Policy::from_blob(&buf[..n]).unwrap(), p);
    }
}

//! ArUco dictionaries with OpenCV's definitions, so that markers made by
//! OpenCV's `generateImageMarker` decode bit-identically.
//!
//! Source of the bytes: OpenCV, `modules/objdetect/src/aruco/predefined_dictionaries.hpp`
//! (repository opencv/opencv, read at commit 0617c1efc25249ebe876f928496874aee20ab04f).
//! That file stores each marker in its four rotations, row by row, most
//! significant bit first, a set bit meaning a white cell; only rotation 0 is
//! copied here (the other three are computed, and a test holds them against
//! OpenCV's own rotation bytes for several markers). As in OpenCV's
//! `aruco_dictionary.cpp` (`getPredefinedDictionary`), `DICT_4X4_50`,
//! `DICT_5X5_50` and `DICT_6X6_50` are the first 50 markers of
//! `DICT_4X4_1000_BYTES`, `DICT_5X5_1000_BYTES` and `DICT_6X6_1000_BYTES`, with
//! `maxCorrectionBits` (4-1)/2 = 1, (8-1)/2 = 3 and (13-1)/2 = 6.
//!
//! `DICT_ARUCO_ORIGINAL` (1024 markers of 5x5, `maxCorrectionBits` (3-1)/2 = 1)
//! is the original ArUco code: each of the five rows carries two bits of the
//! id, most significant first, as one of the words 10000, 10111, 01001, 01110.
//! It is generated from that rule rather than copied; a test holds it against
//! the bytes of OpenCV's `DICT_ARUCO_BYTES` for ids read from that file.

use core::fmt;

/// A predefined dictionary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum DictionaryName {
    /// OpenCV `DICT_4X4_50` (the default).
    #[default]
    #[serde(rename = "DICT_4X4_50")]
    #[value(name = "DICT_4X4_50")]
    Dict4x4_50,
    /// OpenCV `DICT_5X5_50`.
    #[serde(rename = "DICT_5X5_50")]
    #[value(name = "DICT_5X5_50")]
    Dict5x5_50,
    /// OpenCV `DICT_6X6_50`.
    #[serde(rename = "DICT_6X6_50")]
    #[value(name = "DICT_6X6_50")]
    Dict6x6_50,
    /// OpenCV `DICT_ARUCO_ORIGINAL`.
    #[serde(rename = "DICT_ARUCO_ORIGINAL")]
    #[value(name = "DICT_ARUCO_ORIGINAL")]
    ArucoOriginal,
}

impl fmt::Display for DictionaryName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Dict4x4_50 => "DICT_4X4_50",
            Self::Dict5x5_50 => "DICT_5X5_50",
            Self::Dict6x6_50 => "DICT_6X6_50",
            Self::ArucoOriginal => "DICT_ARUCO_ORIGINAL",
        })
    }
}

/// `DICT_4X4_1000_BYTES[0..50][0]` of OpenCV.
const DICT_4X4_50_ROT0: [[u8; 2]; 50] = [
    [181, 50],
    [15, 154],
    [51, 45],
    [153, 70],
    [84, 158],
    [121, 205],
    [158, 46],
    [196, 242],
    [254, 218],
    [207, 86],
    [249, 145],
    [17, 167],
    [14, 183],
    [42, 15],
    [36, 177],
    [38, 62],
    [70, 101],
    [102, 0],
    [108, 94],
    [118, 175],
    [134, 139],
    [176, 43],
    [204, 213],
    [221, 130],
    [254, 71],
    [148, 113],
    [172, 228],
    [165, 84],
    [33, 35],
    [52, 111],
    [68, 21],
    [87, 178],
    [158, 207],
    [240, 203],
    [8, 174],
    [9, 41],
    [24, 117],
    [4, 255],
    [13, 246],
    [28, 90],
    [23, 24],
    [42, 40],
    [50, 140],
    [56, 178],
    [36, 232],
    [46, 235],
    [45, 63],
    [75, 100],
    [80, 46],
    [80, 19],
];

/// `DICT_5X5_1000_BYTES[0..50][0]` of OpenCV.
const DICT_5X5_50_ROT0: [[u8; 4]; 50] = [
    [162, 217, 94, 0],
    [14, 3, 115, 0],
    [215, 135, 110, 1],
    [129, 202, 251, 1],
    [215, 90, 146, 0],
    [234, 4, 22, 1],
    [105, 235, 246, 0],
    [113, 10, 53, 1],
    [134, 176, 153, 0],
    [152, 159, 210, 1],
    [158, 119, 1, 1],
    [209, 109, 96, 0],
    [243, 21, 136, 1],
    [47, 56, 179, 0],
    [254, 126, 84, 0],
    [40, 241, 191, 1],
    [75, 211, 172, 0],
    [95, 81, 55, 1],
    [123, 38, 226, 0],
    [131, 14, 244, 0],
    [150, 237, 58, 1],
    [168, 114, 32, 0],
    [181, 134, 80, 1],
    [93, 9, 111, 0],
    [206, 104, 17, 1],
    [210, 204, 185, 0],
    [225, 231, 69, 1],
    [17, 33, 35, 0],
    [29, 203, 57, 0],
    [18, 17, 29, 1],
    [19, 155, 183, 0],
    [27, 68, 57, 1],
    [32, 104, 103, 0],
    [37, 85, 100, 0],
    [35, 33, 221, 0],
    [61, 55, 245, 0],
    [76, 197, 86, 0],
    [65, 104, 128, 1],
    [77, 86, 142, 1],
    [67, 30, 57, 0],
    [86, 148, 18, 1],
    [82, 151, 207, 0],
    [108, 36, 251, 1],
    [97, 132, 236, 1],
    [109, 63, 24, 1],
    [116, 177, 61, 0],
    [116, 220, 203, 1],
    [124, 164, 3, 0],
    [122, 200, 146, 1],
    [123, 91, 235, 1],
];

/// `DICT_6X6_1000_BYTES[0..50][0]` of OpenCV.
const DICT_6X6_50_ROT0: [[u8; 5]; 50] = [
    [30, 61, 216, 42, 6],
    [14, 251, 163, 137, 1],
    [21, 144, 126, 172, 13],
    [201, 27, 48, 105, 14],
    [214, 7, 214, 225, 5],
    [216, 232, 224, 230, 8],
    [66, 104, 180, 31, 5],
    [136, 165, 15, 41, 10],
    [48, 125, 82, 79, 13],
    [60, 47, 52, 179, 12],
    [69, 223, 199, 78, 3],
    [72, 216, 91, 37, 7],
    [113, 5, 88, 252, 6],
    [134, 220, 250, 208, 7],
    [141, 114, 169, 63, 6],
    [162, 184, 157, 205, 14],
    [9, 253, 30, 156, 4],
    [21, 77, 189, 24, 15],
    [48, 10, 49, 14, 2],
    [72, 7, 239, 175, 13],
    [86, 223, 17, 219, 6],
    [102, 136, 50, 116, 12],
    [118, 232, 203, 120, 1],
    [154, 83, 217, 207, 3],
    [169, 203, 132, 2, 4],
    [198, 117, 73, 73, 0],
    [193, 210, 136, 148, 1],
    [231, 72, 8, 82, 11],
    [234, 47, 202, 132, 8],
    [233, 99, 183, 123, 1],
    [250, 54, 101, 42, 15],
    [6, 91, 255, 123, 13],
    [5, 65, 215, 45, 6],
    [12, 247, 36, 106, 2],
    [19, 56, 163, 158, 11],
    [21, 168, 147, 231, 4],
    [58, 65, 126, 233, 14],
    [79, 17, 226, 108, 0],
    [83, 13, 182, 210, 0],
    [88, 155, 250, 227, 4],
    [100, 9, 232, 160, 11],
    [96, 83, 122, 137, 1],
    [97, 89, 6, 155, 10],
    [107, 255, 120, 215, 11],
    [112, 173, 150, 164, 15],
    [117, 132, 111, 113, 10],
    [122, 149, 25, 47, 12],
    [134, 9, 118, 10, 10],
    [138, 45, 68, 195, 15],
    [147, 235, 120, 177, 4],
];

/// Most cells a supported marker has (6 x 6).
pub const MAX_MARKER_CELLS: usize = 36;

/// A marker's inner cells, row by row from the top-left, `true` = white.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bits {
    /// Cells per side.
    pub size: usize,
    /// Row-major cells; only the first `size * size` are used.
    pub cells: u64,
}

impl Bits {
    /// The cell at `row`, `col` (true = white).
    pub fn get(&self, row: usize, col: usize) -> bool {
        let i = row * self.size + col;
        (self.cells >> (self.size * self.size - 1 - i)) & 1 == 1
    }

    /// The cells from a row-major list (`true` = white).
    pub fn from_cells(size: usize, cells: &[bool]) -> Self {
        let mut v = 0u64;
        for c in cells.iter().take(size * size) {
            v = (v << 1) | u64::from(*c);
        }
        Self { size, cells: v }
    }

    /// OpenCV's byte list of one rotation (`getByteListFromBits`): row-major,
    /// MSB first, the last byte holding the remaining bits in its low end.
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.size * self.size;
        let mut out = Vec::with_capacity(n.div_ceil(8));
        let mut cur = 0u8;
        let mut k = 0;
        for i in 0..n {
            cur = (cur << 1) | u8::from(self.get(i / self.size, i % self.size));
            k += 1;
            if k == 8 {
                out.push(cur);
                cur = 0;
                k = 0;
            }
        }
        if k != 0 {
            out.push(cur);
        }
        out
    }

    /// Bits from OpenCV's byte list of one rotation (`getBitsFromByteList`).
    pub fn from_bytes(size: usize, bytes: &[u8]) -> Self {
        let n = size * size;
        let mut v = 0u64;
        let full = n / 8;
        for b in bytes.iter().take(full) {
            v = (v << 8) | u64::from(*b);
        }
        let rest = n % 8;
        if rest != 0 {
            let last = bytes.get(full).copied().unwrap_or(0);
            v = (v << rest) | u64::from(last & ((1u8 << rest) - 1));
        }
        Self { size, cells: v }
    }

    /// This pattern turned as OpenCV's rotation `r` of it (`r` in 0..4):
    /// rotation 1 has cell (row, col) = cell (col, size-1-row) of rotation 0.
    pub fn rotated(&self, r: usize) -> Self {
        let mut cur = *self;
        for _ in 0..(r % 4) {
            let n = cur.size;
            let mut cells = [false; MAX_MARKER_CELLS];
            for row in 0..n {
                for col in 0..n {
                    cells[row * n + col] = cur.get(col, n - 1 - row);
                }
            }
            cur = Self::from_cells(n, &cells[..n * n]);
        }
        cur
    }

    /// Cells that differ.
    pub fn distance(&self, other: &Self) -> u32 {
        (self.cells ^ other.cells).count_ones()
    }
}

/// A match of observed cells to a dictionary marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Identified {
    /// Marker id.
    pub id: u16,
    /// The rotation r with `observed ~ marker.rotated(r)`.
    pub rotation: usize,
    /// Cells corrected.
    pub corrected_bits: u32,
}

/// A dictionary: marker size and each marker's rotation-0 cells.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dictionary {
    /// Which one.
    pub name: DictionaryName,
    /// Cells per side.
    pub marker_size: usize,
    /// OpenCV's `maxCorrectionBits`.
    pub max_correction_bits: u32,
    /// Rotation 0 of every marker; rotations 1..3 follow in `rotations`.
    rotations: Vec<[Bits; 4]>,
}

impl Dictionary {
    /// The predefined dictionary `name`.
    pub fn predefined(name: DictionaryName) -> Self {
        let (marker_size, max_correction_bits, rot0): (usize, u32, Vec<Bits>) = match name {
            DictionaryName::Dict4x4_50 => (4, 1, DICT_4X4_50_ROT0.iter().map(|b| Bits::from_bytes(4, b)).collect()),
            DictionaryName::Dict5x5_50 => (5, 3, DICT_5X5_50_ROT0.iter().map(|b| Bits::from_bytes(5, b)).collect()),
            DictionaryName::Dict6x6_50 => (6, 6, DICT_6X6_50_ROT0.iter().map(|b| Bits::from_bytes(6, b)).collect()),
            DictionaryName::ArucoOriginal => (5, 1, (0..1024).map(aruco_original).collect()),
        };
        let rotations = rot0
            .into_iter()
            .map(|b| [b, b.rotated(1), b.rotated(2), b.rotated(3)])
            .collect();
        Self {
            name,
            marker_size,
            max_correction_bits,
            rotations,
        }
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.rotations.len()
    }

    /// True when the dictionary has no markers (never for a predefined one).
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }

    /// Rotation 0 of marker `id`, or `None` past the end.
    pub fn marker(&self, id: u16) -> Option<Bits> {
        self.rotations.get(usize::from(id)).map(|r| r[0])
    }

    /// The marker whose some rotation is within `floor(max_correction_bits *
    /// correction_rate)` cells of `observed`, first id first (as OpenCV's
    /// `Dictionary::identify`), with the rotation of least distance.
    pub fn identify(&self, observed: &Bits, correction_rate: f64) -> Option<Identified> {
        if observed.size != self.marker_size {
            return None;
        }
        let max_bits = (f64::from(self.max_correction_bits) * correction_rate.clamp(0.0, 1.0)) as u32;
        for (id, rots) in self.rotations.iter().enumerate() {
            let (rotation, d) = rots
                .iter()
                .enumerate()
                .map(|(r, b)| (r, b.distance(observed)))
                .min_by_key(|&(_, d)| d)
                .unwrap_or((0, u32::MAX));
            if d <= max_bits {
                return Some(Identified {
                    id: id as u16,
                    rotation,
                    corrected_bits: d,
                });
            }
        }
        None
    }

    /// Smallest distance between two markers over all rotations, and of a
    /// marker to its own other rotations (the dictionary's `tau`).
    pub fn min_distance(&self) -> u32 {
        let mut best = u32::MAX;
        for (i, a) in self.rotations.iter().enumerate() {
            for r in 1..4 {
                best = best.min(a[0].distance(&a[r]));
            }
            for b in &self.rotations[i + 1..] {
                for rb in b {
                    best = best.min(a[0].distance(rb));
                }
            }
        }
        best
    }
}

/// The original ArUco code word of `id` (0..1024): five rows, two id bits
/// each (most significant first), as 10000, 10111, 01001 or 01110.
fn aruco_original(id: u16) -> Bits {
    const WORDS: [u64; 4] = [0b10000, 0b10111, 0b01001, 0b01110];
    let mut v = 0u64;
    for row in 0..5 {
        let two = (id >> (8 - 2 * row)) & 0b11;
        v = (v << 5) | WORDS[usize::from(two)];
    }
    Bits { size: 5, cells: v }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    const ALL: [DictionaryName; 4] = [
        DictionaryName::Dict4x4_50,
        DictionaryName::Dict5x5_50,
        DictionaryName::Dict6x6_50,
        DictionaryName::ArucoOriginal,
    ];

    #[test]
    fn computed_rotations_equal_opencv_rotation_bytes() {
        // (dictionary, id, rotations 1..3 as in predefined_dictionaries.hpp)
        let d4 = Dictionary::predefined(DictionaryName::Dict4x4_50);
        let m = d4.marker(0).unwrap();
        assert_eq!(m.to_bytes(), vec![181, 50]);
        assert_eq!(m.rotated(1).to_bytes(), vec![235, 72]);
        assert_eq!(m.rotated(2).to_bytes(), vec![76, 173]);
        assert_eq!(m.rotated(3).to_bytes(), vec![18, 215]);
        let m = d4.marker(1).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![101, 71]);
        assert_eq!(m.rotated(3).to_bytes(), vec![226, 166]);
        let m = d4.marker(26).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![10, 126]);
        let d5 = Dictionary::predefined(DictionaryName::Dict5x5_50);
        let m = d5.marker(0).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![82, 46, 217, 1]);
        assert_eq!(m.rotated(2).to_bytes(), vec![61, 77, 162, 1]);
        assert_eq!(m.rotated(3).to_bytes(), vec![205, 186, 37, 0]);
        let m = d5.marker(49).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![236, 255, 225, 1]);
        let d6 = Dictionary::predefined(DictionaryName::Dict6x6_50);
        let m = d6.marker(0).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![227, 186, 70, 49, 9]);
        assert_eq!(m.rotated(2).to_bytes(), vec![101, 65, 187, 199, 8]);
        assert_eq!(m.rotated(3).to_bytes(), vec![152, 198, 37, 220, 7]);
        let m = d6.marker(48).unwrap();
        assert_eq!(m.rotated(1).to_bytes(), vec![39, 19, 65, 47, 11]);
    }

    #[test]
    fn generated_aruco_original_equals_opencv_bytes() {
        let d = Dictionary::predefined(DictionaryName::ArucoOriginal);
        assert_eq!(d.len(), 1024);
        // DICT_ARUCO_BYTES[id] = {rotation 0, rotation 1, ...} from the OpenCV file
        let cases: [(u16, [u8; 4], [u8; 4]); 8] = [
            (0, [132, 33, 8, 0], [0, 0, 15, 1]),
            (1, [132, 33, 11, 1], [8, 66, 15, 1]),
            (2, [132, 33, 4, 1], [8, 0, 31, 0]),
            (3, [132, 33, 7, 0], [0, 66, 31, 0]),
            (4, [132, 33, 120, 0], [16, 132, 15, 1]),
            (8, [132, 32, 152, 0], [16, 0, 46, 1]),
            (16, [132, 47, 8, 0], [33, 8, 15, 1]),
            (1023, [115, 156, 231, 0], [7, 255, 240, 0]),
        ];
        for (id, r0, r1) in cases {
            let m = d.marker(id).unwrap();
            assert_eq!(m.to_bytes(), r0.to_vec(), "id {id}");
            assert_eq!(m.rotated(1).to_bytes(), r1.to_vec(), "id {id} rotation 1");
        }
    }

    #[test]
    fn dictionaries_keep_their_design_distance() {
        // tau >= 2 * maxCorrectionBits + 1 in each: a mistyped byte would break it
        // (the original ArUco code has rotation-symmetric markers, e.g. id 1023,
        // so its tau is 0 by design)
        for name in &ALL[..3] {
            let name = *name;
            let d = Dictionary::predefined(name);
            let tau = d.min_distance();
            assert!(tau > 2 * d.max_correction_bits, "{name}: tau {tau}");
        }
        assert_eq!(Dictionary::predefined(DictionaryName::Dict4x4_50).min_distance(), 4);
    }

    #[test]
    fn every_marker_in_every_rotation_decodes_to_itself() {
        for name in ALL {
            let d = Dictionary::predefined(name);
            for id in 0..d.len() as u16 {
                for r in 0..4 {
                    let seen = d.marker(id).unwrap().rotated(r);
                    let got = d.identify(&seen, 0.6).unwrap();
                    assert_eq!((got.id, got.corrected_bits), (id, 0), "{name}");
                    // a rotation-symmetric marker may match in an equivalent rotation
                    assert_eq!(d.marker(id).unwrap().rotated(got.rotation), seen, "{name} {id} {r}");
                }
            }
        }
    }

    #[test]
    fn flipped_bits_up_to_the_correction_limit_are_corrected() {
        for name in ALL {
            let d = Dictionary::predefined(name);
            let limit = d.max_correction_bits; // at correction rate 1.0
            let n = d.marker_size * d.marker_size;
            for id in [0u16, 7, 31, 49] {
                let m = d.marker(id).unwrap().rotated(id as usize % 4);
                let mut flipped = m;
                for k in 0..limit as usize {
                    flipped.cells ^= 1 << ((k * 7 + id as usize) % n);
                }
                assert_eq!(flipped.distance(&m), limit);
                let got = d.identify(&flipped, 1.0).unwrap();
                assert_eq!((got.id, got.corrected_bits), (id, limit), "{name} id {id}");
                // OpenCV's default rate 0.6 corrects floor(0.6 * maxCorrectionBits)
                let at_default = d.identify(&flipped, 0.6);
                if limit > (f64::from(d.max_correction_bits) * 0.6) as u32 {
                    assert!(at_default.is_none_or(|g| g.id != id || g.corrected_bits < limit));
                }
            }
        }
    }

    #[test]
    fn a_wrong_size_or_random_pattern_is_not_a_marker() {
        let d = Dictionary::predefined(DictionaryName::Dict6x6_50);
        assert!(d.identify(&Bits { size: 4, cells: 0 }, 1.0).is_none());
        assert!(d.identify(&Bits { size: 6, cells: 0 }, 0.6).is_none());
    }
}

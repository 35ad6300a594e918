//! Reading a candidate's cells: its perspective removed (a homography onto a
//! square of `perspective_remove_px_per_cell` pixels per cell, bilinear
//! samples), an Otsu threshold of those samples, each cell's share of white
//! pixels inside it (a margin of `ignored_margin_per_cell` of the cell left
//! out), then the black border checked, as OpenCV's `_extractBits` and
//! `_getBorderErrors` do.

use image::{GrayImage, Luma};
use nalgebra::Vector2;

use crate::perception::candidates::Candidate;
use crate::perception::dictionary::{Bits, MAX_MARKER_CELLS};
use crate::perception::homography;

/// Bit-reading settings (OpenCV's names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BitParams {
    /// Pixels per cell of the perspective-free square.
    pub perspective_remove_px_per_cell: u32,
    /// Share of each cell's side ignored on each side.
    pub ignored_margin_per_cell: f64,
    /// Below this standard deviation of the samples, the candidate is uniform
    /// and refused (grey levels).
    pub min_otsu_std_dev: f64,
    /// Largest share of the inner cells' count that may be white border cells.
    pub max_erroneous_bits_in_border_rate: f64,
}

impl Default for BitParams {
    fn default() -> Self {
        Self {
            perspective_remove_px_per_cell: 4,
            ignored_margin_per_cell: 0.13,
            min_otsu_std_dev: 5.0,
            max_erroneous_bits_in_border_rate: 0.35,
        }
    }
}

/// Why a candidate's cells were not read as a marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BitsError {
    /// The quad is degenerate.
    Degenerate,
    /// Too little contrast inside it.
    Uniform,
    /// Too many white cells in the black border.
    Border(u32),
}

/// Bilinear sample of `gray` at `p` (pixel centres at integers; clamped).
pub fn sample(gray: &GrayImage, p: Vector2<f64>) -> f64 {
    let (w, h) = gray.dimensions();
    let x = p.x.clamp(0.0, f64::from(w) - 1.0);
    let y = p.y.clamp(0.0, f64::from(h) - 1.0);
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - f64::from(x0), y - f64::from(y0));
    let g = |x: u32, y: u32| f64::from(gray.get_pixel(x, y).0[0]);
    let top = g(x0, y0) * (1.0 - fx) + g(x1, y0) * fx;
    let bottom = g(x0, y1) * (1.0 - fx) + g(x1, y1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// Reads the `marker_size` x `marker_size` inner cells of `candidate` (a
/// border of one cell around them).
pub fn read_bits(
    gray: &GrayImage,
    candidate: &Candidate,
    marker_size: usize,
    params: &BitParams,
) -> Result<Bits, BitsError> {
    let cells = marker_size + 2;
    let ppc = params.perspective_remove_px_per_cell.max(1) as usize;
    let side = (cells * ppc) as f64;
    let square = [
        Vector2::new(0.0, 0.0),
        Vector2::new(side, 0.0),
        Vector2::new(side, side),
        Vector2::new(0.0, side),
    ];
    // OpenCV maps the corners to the square's pixel corners (0 and side - 1);
    // here the canonical square's edges are the marker's edges, pixel
    // centres at k + 0.5
    let h = homography::from_four(&square, &candidate.corners).ok_or(BitsError::Degenerate)?;
    let n = cells * ppc;
    let mut warped = GrayImage::new(n as u32, n as u32);
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    for y in 0..n {
        for x in 0..n {
            let p = homography::apply(&h, Vector2::new(x as f64 + 0.5, y as f64 + 0.5));
            let v = sample(gray, p);
            sum += v;
            sum2 += v * v;
            warped.put_pixel(x as u32, y as u32, Luma([v.round().clamp(0.0, 255.0) as u8]));
        }
    }
    let count = (n * n) as f64;
    let mean = sum / count;
    let std = (sum2 / count - mean * mean).max(0.0).sqrt();
    if std < params.min_otsu_std_dev {
        return Err(BitsError::Uniform);
    }
    let otsu = imageproc::contrast::otsu_level(&warped);
    let margin = (params.ignored_margin_per_cell * ppc as f64) as usize;
    let mut white = [false; 64];
    for row in 0..cells {
        for col in 0..cells {
            let mut on = 0;
            let mut total = 0;
            for y in (row * ppc + margin)..((row + 1) * ppc - margin) {
                for x in (col * ppc + margin)..((col + 1) * ppc - margin) {
                    total += 1;
                    if warped.get_pixel(x as u32, y as u32).0[0] > otsu {
                        on += 1;
                    }
                }
            }
            white[row * cells + col] = on * 2 > total;
        }
    }
    let mut border_errors = 0u32;
    for row in 0..cells {
        for col in 0..cells {
            let is_border = row == 0 || col == 0 || row == cells - 1 || col == cells - 1;
            if is_border && white[row * cells + col] {
                border_errors += 1;
            }
        }
    }
    let max_errors = (marker_size as f64 * marker_size as f64 * params.max_erroneous_bits_in_border_rate) as u32;
    if border_errors > max_errors {
        return Err(BitsError::Border(border_errors));
    }
    let mut inner = [false; MAX_MARKER_CELLS];
    for row in 0..marker_size {
        for col in 0..marker_size {
            inner[row * marker_size + col] = white[(row + 1) * cells + col + 1];
        }
    }
    Ok(Bits::from_cells(marker_size, &inner[..marker_size * marker_size]))
}

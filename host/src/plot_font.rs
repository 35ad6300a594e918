//! The font the PNG figures are labelled with: plotters' `ab_glyph` backend
//! needs one registered once per process. DejaVu Sans (Debian's
//! `fonts-dejavu-core`) is looked for in the usual places, or
//! `TWINARM_FONT` names a TTF file.

use std::path::PathBuf;
use std::sync::OnceLock;

/// The family name figures use.
pub const FAMILY: &str = "sans-serif";

const CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
];

static REGISTERED: OnceLock<Result<PathBuf, String>> = OnceLock::new();

/// Registers the font (once); the error says where it was looked for.
pub fn ensure() -> Result<(), String> {
    REGISTERED
        .get_or_init(|| {
            let mut paths: Vec<PathBuf> = Vec::new();
            if let Some(p) = std::env::var_os("TWINARM_FONT") {
                paths.push(PathBuf::from(p));
            }
            paths.extend(CANDIDATES.iter().map(PathBuf::from));
            for p in &paths {
                if let Ok(bytes) = std::fs::read(p) {
                    // registered for the life of the process, once
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    return plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, bytes)
                        .map(|()| p.clone())
                        .map_err(|_| format!("{}: not a usable TrueType font", p.display()));
                }
            }
            Err(format!(
                "no font for the figures: install fonts-dejavu-core or set TWINARM_FONT to a .ttf file (looked in {})",
                paths
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
        .clone()
        .map(|_| ())
}

//! Embeds the built page (`ui/web/dist`, committed) into the `twinarm`
//! binary: writes `$OUT_DIR/page.rs`, a table of every file's path and bytes
//! (`include_bytes!`), which `ui::page` serves. A missing `dist` gives an
//! empty table (`twinarm ui` then says how to build the page).

use core::fmt::Write as _;
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if path.is_dir() {
            files(&path, out)?;
        } else {
            out.push(path);
        }
    }
    Ok(())
}

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let dist = manifest.join("../ui/web/dist");
    println!("cargo:rerun-if-changed={}", dist.display());
    let mut found = Vec::new();
    if dist.is_dir()
        && let Err(e) = files(&dist, &mut found)
    {
        println!(
            "cargo:warning=cannot read {}: {e}; the page is not embedded",
            dist.display()
        );
        found.clear();
    }
    found.sort();
    let mut code = String::from("/// Every file of the built page: its path under `dist/` and its bytes.\n");
    code.push_str("pub(crate) static PAGE_FILES: &[(&str, &[u8])] = &[\n");
    for path in &found {
        println!("cargo:rerun-if-changed={}", path.display());
        let Ok(rel) = path.strip_prefix(&dist) else { continue };
        let rel = rel.to_string_lossy().replace('\\', "/");
        let _ = writeln!(code, "    ({rel:?}, include_bytes!({:?})),", path.display().to_string());
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default()).join("page.rs");
    if let Err(e) = std::fs::write(&out, code) {
        println!("cargo:warning=cannot write {}: {e}", out.display());
    }
}

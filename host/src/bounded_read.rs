//! Reading a file in bounded memory: at most `limit + 1` bytes are ever read,
//! whatever the file is (`/dev/zero`, a FIFO, a file growing while read), so
//! a size limit holds before anything is allocated past it.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Largest text file (TOML or JSON settings) read, bytes; a shipped one is a few KiB.
pub const MAX_TEXT_FILE_BYTES: u64 = 1 << 20;

/// Reads the whole file at `path`, refusing one of more than `limit` bytes
/// with [`io::ErrorKind::FileTooLarge`] ("more than N bytes").
pub fn read_max(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let file = File::open(path)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!("more than {limit} bytes, the most this file may have"),
        ));
    }
    Ok(bytes)
}

/// [`read_max`] as UTF-8 text (not UTF-8: [`io::ErrorKind::InvalidData`]).
pub fn read_text_max(path: &Path, limit: u64) -> io::Result<String> {
    String::from_utf8(read_max(path, limit)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

/// A settings file (TOML or JSON) as text, at most [`MAX_TEXT_FILE_BYTES`].
pub fn read_text_file(path: &Path) -> io::Result<String> {
    read_text_max(path, MAX_TEXT_FILE_BYTES)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn an_endless_device_is_refused_after_the_limit() {
        let e = read_max(Path::new("/dev/zero"), 1000).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::FileTooLarge);
        assert!(e.to_string().contains("more than 1000 bytes"), "{e}");
    }

    #[test]
    fn a_file_at_the_limit_is_read_whole() {
        let dir = std::env::temp_dir().join(format!("twinarm-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f");
        std::fs::write(&p, [7u8; 1000]).unwrap();
        assert_eq!(read_max(&p, 1000).unwrap().len(), 1000);
        assert_eq!(read_max(&p, 999).unwrap_err().kind(), io::ErrorKind::FileTooLarge);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! Who may use `twinarm ui` and which files it reads: a per-process token
//! the page fetches from `/token` (no CORS headers, so another site's page
//! cannot read it) and sends on `/ws`; WebSocket upgrades whose `Origin` is
//! not the page's own are refused; requests whose `Host` is not the
//! server's are refused (DNS rebinding); scene and recording files are read
//! only under the data directory.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The per-process token: 128 bits from the OS, hex.
pub fn new_token() -> Result<String, String> {
    let mut bytes = [0_u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| format!("cannot read /dev/urandom for the session token: {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Whether `host` (a `Host` header: name or address, with a port) names
/// this server: a loopback name, or the address it is bound to.
pub fn host_allowed(host: &str, bound: &core::net::SocketAddr) -> bool {
    let (name, port) = match host.rsplit_once(':') {
        Some((n, p)) => (n, p),
        None => return false,
    };
    if port.parse::<u16>().ok() != Some(bound.port()) {
        return false;
    }
    let name = name.trim_start_matches('[').trim_end_matches(']');
    matches!(name, "localhost" | "127.0.0.1" | "::1") || name == bound.ip().to_string()
}

/// Whether a WebSocket upgrade's `Origin` is the page's own (`http://` +
/// the request's `Host`). No `Origin` (not a browser) passes: the token
/// still has to be right.
pub fn origin_allowed(origin: Option<&str>, host: &str) -> bool {
    match origin {
        None => true,
        Some(o) => o == format!("http://{host}") || o == format!("https://{host}"),
    }
}

/// Compares two tokens in time independent of where they differ.
pub fn token_matches(given: &str, expected: &str) -> bool {
    given.len() == expected.len()
        && given
            .bytes()
            .zip(expected.bytes())
            .fold(0_u8, |acc, (a, b)| acc | (a ^ b))
            == 0
}

/// The directory scene and recording files are read from.
#[derive(Clone, Debug)]
pub struct DataDir {
    root: PathBuf,
}

impl DataDir {
    /// `dir` (made absolute and resolved); it must exist.
    pub fn new(dir: &Path) -> Result<Self, String> {
        let root = dir
            .canonicalize()
            .map_err(|e| format!("data directory {}: {e}", dir.display()))?;
        if !root.is_dir() {
            return Err(format!("data directory {}: not a directory", dir.display()));
        }
        Ok(Self { root })
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `path` (relative to the directory, or absolute) if it is a file
    /// under the directory once links are resolved; otherwise why not,
    /// naming `path` and never the file's contents.
    pub fn resolve(&self, path: &str) -> Result<PathBuf, String> {
        let p = Path::new(path);
        let joined = if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.root.join(p)
        };
        let real = joined.canonicalize().map_err(|e| {
            format!(
                "{path}: cannot open it under the data directory {}: {e}",
                self.root.display()
            )
        })?;
        if !real.starts_with(&self.root) {
            return Err(format!(
                "{path}: outside the data directory {}: only files under it are read",
                self.root.display()
            ));
        }
        if !real.is_file() {
            return Err(format!("{path}: not a file"));
        }
        Ok(real)
    }
}

/// A file error for the page: the parser's message is kept only when it
/// quotes nothing (serde quotes the offending text of the file).
pub fn without_contents(message: &str) -> String {
    match message.find(['`', '"', '\'']) {
        None => message.to_string(),
        Some(i) => format!("{} (the file's text is not shown)", message[..i].trim_end()),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn hosts_and_origins_are_the_servers_own() {
        let bound: core::net::SocketAddr = "127.0.0.1:8080".parse().unwrap();
        assert!(host_allowed("127.0.0.1:8080", &bound));
        assert!(host_allowed("localhost:8080", &bound));
        assert!(host_allowed("[::1]:8080", &bound));
        assert!(!host_allowed("evil.example:8080", &bound));
        assert!(!host_allowed("127.0.0.1:9090", &bound));
        assert!(!host_allowed("127.0.0.1", &bound));
        assert!(origin_allowed(Some("http://127.0.0.1:8080"), "127.0.0.1:8080"));
        assert!(!origin_allowed(Some("http://evil.example"), "127.0.0.1:8080"));
        assert!(origin_allowed(None, "127.0.0.1:8080"));
        assert!(token_matches("abc", "abc"));
        assert!(!token_matches("abd", "abc"));
        assert!(!token_matches("ab", "abc"));
        let t = new_token().unwrap();
        assert_eq!(t.len(), 32);
        assert_ne!(t, new_token().unwrap());
    }

    #[test]
    fn files_outside_the_data_directory_are_refused_without_their_contents() {
        let dir = DataDir::new(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap();
        assert!(dir.resolve("Cargo.toml").is_ok());
        let e = dir.resolve("/etc/passwd").unwrap_err();
        assert!(e.contains("outside the data directory"), "{e}");
        let e = dir.resolve("../Cargo.toml").unwrap_err();
        assert!(e.contains("outside"), "{e}");
        assert!(dir.resolve("no/such.json").unwrap_err().contains("cannot open"));
        assert_eq!(
            without_contents("unknown field `root:x:0:0`, expected one of"),
            "unknown field (the file's text is not shown)"
        );
        assert_eq!(without_contents("missing field cubes"), "missing field cubes");
    }
}

//! The built page, embedded in the binary at build time (`host/build.rs`
//! reads the committed `ui/web/dist`), so `twinarm ui` serves it with
//! nothing else installed. `cargo xtask ci` checks that the committed build
//! equals a fresh `npm run build`.

use axum::http::{StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};

include!(concat!(env!("OUT_DIR"), "/page.rs"));

/// True when the binary carries a page (an `index.html`).
pub fn is_embedded() -> bool {
    file("index.html").is_some()
}

/// The bytes of the embedded file at `path` (relative to `dist/`).
pub fn file(path: &str) -> Option<&'static [u8]> {
    PAGE_FILES.iter().find(|(p, _)| *p == path).map(|(_, b)| *b)
}

/// The `Content-Type` of `path`, by its extension.
pub fn content_type(path: &str) -> &'static str {
    match path.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("ico") => "image/x-icon",
        Some("wasm") => "application/wasm",
        _ => "application/octet-stream",
    }
}

/// Serves the embedded file the request's path names (`/` and directories: their `index.html`).
pub async fn serve(uri: Uri) -> Response {
    let mut path = uri.path().trim_start_matches('/').to_string();
    if path.is_empty() || path.ends_with('/') {
        path.push_str("index.html");
    }
    match file(&path) {
        Some(bytes) => ([(header::CONTENT_TYPE, content_type(&path))], bytes).into_response(),
        None => (
            StatusCode::NOT_FOUND,
            format!("not found: /{path} is not a file of the embedded page"),
        )
            .into_response(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::panic)]

    use super::*;

    #[test]
    fn the_committed_page_is_embedded_with_its_assets() {
        let Some(index) = file("index.html") else {
            panic!(
                "ui/web/dist/index.html is not embedded: {:?}",
                PAGE_FILES.iter().map(|(p, _)| p).collect::<Vec<_>>()
            );
        };
        let index = String::from_utf8_lossy(index);
        // every asset the page loads is embedded too
        for (path, _) in PAGE_FILES.iter().filter(|(p, _)| p.starts_with("assets/")) {
            assert!(
                index.contains(path),
                "{path} is embedded but index.html does not load it"
            );
        }
        assert!(PAGE_FILES.iter().any(|(p, _)| p.ends_with(".js")));
        // paths-check: allow-next-line (a path of the page's build, not the repository's assets/)
        assert_eq!(content_type("assets/index.js"), "text/javascript; charset=utf-8");
        assert_eq!(content_type("index.html"), "text/html; charset=utf-8");
    }
}

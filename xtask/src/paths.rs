//! `cargo xtask paths` (and the first step of `cargo xtask ci`): the
//! repository names only itself. Every tracked text file (`git ls-files`) is
//! read, and each finding names its file and line:
//!
//! - a path out of the repository: the reference directory or the paper's
//!   text file kept beside the checkout, an absolute path under the work
//!   directory, a design or style document that is not one of ours, or a
//!   relative path whose `..` climb above the repository's root;
//! - a Markdown link `[text](target)` (outside code fences) whose target,
//!   relative to the Markdown file, is not a tracked file or folder;
//! - a mention of a file under `docs/` (a name with an extension) or of an
//!   `assets/` path, from the repository's root, that is not a tracked file
//!   or folder; `*` in an assets path matches within one path component;
//! - a mention of one of the `docs/` pages by its name (`NAME.md`, bare or
//!   after other folders) that leads to it neither from the root nor from the
//!   file's own folder.
//!
//! A line that must name such a path (a test input, say a traversal the page
//! server must refuse) is let through by a comment on the line before it
//! that contains [`ALLOW`] and says why.

use std::collections::BTreeSet;
use std::fmt;
use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

/// Needles built in pieces, so that this file does not name them itself.
const REFERENCE_DIR: &str = concat!("shared", "/", "reference");
const PAPER_TEXT: &str = concat!("paper", ".", "txt");
const WORK_DIR: &str = concat!("/", "work", "/");
/// Documents that live beside the checkout, not in it (ours: `docs/design.md`).
const OUTSIDE_DOCS: [&str; 3] = [
    concat!("DESIGN", ".md"),
    concat!("STYLE", ".md"),
    concat!("BRIEF", ".md"),
];

/// The marker that lets the next line through.
pub(crate) const ALLOW: &str = "paths-check: allow-next-line";

/// One problem: where, and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Finding {
    /// The tracked file, relative to the root.
    pub(crate) file: String,
    /// 1-based line.
    pub(crate) line: usize,
    /// What is wrong.
    pub(crate) problem: String,
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.file, self.line, self.problem)
    }
}

/// The tracked files and the folders that hold them.
#[derive(Debug, Default)]
pub(crate) struct Tracked {
    files: BTreeSet<String>,
    dirs: BTreeSet<String>,
}

impl Tracked {
    /// From the paths `git ls-files` prints.
    pub(crate) fn new<I: IntoIterator<Item = S>, S: Into<String>>(files: I) -> Self {
        let mut t = Self::default();
        for f in files {
            let f = f.into();
            let mut end = 0;
            while let Some(i) = f[end..].find('/') {
                end += i;
                t.dirs.insert(f[..end].to_owned());
                end += 1;
            }
            t.files.insert(f);
        }
        t
    }

    /// The names of the Markdown pages directly in `docs/`.
    fn doc_pages(&self) -> Vec<String> {
        self.files
            .iter()
            .filter_map(|f| f.strip_prefix("docs/"))
            .filter(|n| !n.contains('/') && n.ends_with(".md"))
            .map(str::to_owned)
            .collect()
    }

    fn exists(&self, path: &str) -> bool {
        let p = path.trim_end_matches('/');
        p.is_empty() || self.files.contains(p) || self.dirs.contains(p)
    }

    /// Whether a tracked file matches `pattern`, `*` standing for any run of
    /// characters within one path component.
    fn matches(&self, pattern: &str) -> bool {
        let pattern = pattern.trim_end_matches('/');
        self.files.iter().chain(self.dirs.iter()).any(|f| glob(pattern, f))
    }
}

fn glob(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((head, tail)) => {
            let Some(rest) = name.strip_prefix(head) else {
                return false;
            };
            // `*` takes 0.. characters, never a `/`
            let mut end = 0;
            loop {
                if glob(tail, &rest[end..]) {
                    return true;
                }
                match rest[end..].chars().next() {
                    Some(c) if c != '/' => end += c.len_utf8(),
                    _ => return false,
                }
            }
        }
    }
}

/// A character that can be part of a path.
fn path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-' | '/')
}

/// Whether the text before byte `at` ends a path (so a needle at `at` starts one).
fn starts_token(text: &str, at: usize) -> bool {
    text[..at].chars().next_back().is_none_or(|c| !path_char(c))
}

/// The path token at `at`: path characters (and `*`), without trailing punctuation.
fn token_at(text: &str, at: usize) -> &str {
    let len = text[at..]
        .find(|c: char| !(path_char(c) || c == '*'))
        .unwrap_or(text.len() - at);
    text[at..at + len].trim_end_matches(['.', ',', ':', ';'])
}

fn line_of(text: &str, at: usize) -> usize {
    text[..at].matches('\n').count() + 1
}

/// `dir` joined with the relative `target`, `..` and `.` resolved; `None`
/// when it climbs above the root.
fn resolve(dir: &str, target: &str) -> Option<String> {
    let mut parts: Vec<&str> = dir.split('/').filter(|p| !p.is_empty()).collect();
    for p in target.split('/') {
        match p {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            p => parts.push(p),
        }
    }
    Some(parts.join("/"))
}

fn parent(file: &str) -> &str {
    file.rsplit_once('/').map_or("", |(d, _)| d)
}

/// The findings in one tracked file's text.
pub(crate) fn check(tracked: &Tracked, file: &str, text: &str) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut find = |at: usize, problem: String| {
        out.push(Finding {
            file: file.to_owned(),
            line: line_of(text, at),
            problem,
        });
    };

    for (at, _) in text.match_indices(REFERENCE_DIR) {
        find(
            at,
            format!("`{REFERENCE_DIR}` is outside the repository: cite docs/cell-facts.md"),
        );
    }
    for (at, _) in text.match_indices(PAPER_TEXT) {
        find(
            at,
            format!("`{PAPER_TEXT}` is outside the repository: cite the paper (Zhou et al., its title)"),
        );
    }
    for (at, _) in text.match_indices(WORK_DIR) {
        if starts_token(text, at) {
            find(
                at,
                format!("`{}`: an absolute path outside the repository", token_at(text, at)),
            );
        }
    }
    for doc in OUTSIDE_DOCS {
        for (at, _) in text.match_indices(doc) {
            if starts_token(text, at) && !tracked.exists(doc) {
                find(
                    at,
                    format!("`{doc}` is not in the repository (the design is docs/design.md)"),
                );
            }
        }
    }
    // a relative path that climbs out
    for (at, _) in text.match_indices("../") {
        if starts_token(text, at) {
            let token = token_at(text, at);
            if resolve(parent(file), token).is_none() {
                find(at, format!("`{token}` climbs out of the repository"));
            }
        }
    }
    // root-relative mentions of docs/ files and assets paths
    for prefix in ["docs/", "assets/"] {
        for (at, _) in text.match_indices(prefix) {
            if !starts_token(text, at) {
                continue;
            }
            let token = token_at(text, at);
            let last = token.rsplit('/').next().unwrap_or("");
            if prefix == "docs/" && !last.contains('.') {
                continue; // a folder, or prose such as "docs/ and assets/"
            }
            let ok = if token.contains('*') {
                tracked.matches(token)
            } else {
                tracked.exists(token)
            };
            if !ok {
                find(at, format!("`{token}` is not a tracked file or folder"));
            }
        }
    }
    // our pages by name: bare or after other folders, they must lead to the page
    for name in tracked.doc_pages() {
        for (at, _) in text.match_indices(name.as_str()) {
            let start = text[..at].trim_end_matches(|c: char| path_char(c) || c == '*').len();
            let token = token_at(text, start);
            if token.rsplit('/').next() != Some(name.as_str()) || text[..start].ends_with(':') {
                continue; // another file's name that ends the same, or a web address
            }
            if token == format!("docs/{name}") {
                continue; // the rule above
            }
            let leads = |dir: &str| resolve(dir, token).is_some_and(|p| tracked.exists(&p));
            if !leads("") && !leads(parent(file)) {
                find(start, format!("`{token}` does not lead to docs/{name}: name it so"));
            }
        }
    }
    if file.ends_with(".md") {
        for (at, target) in markdown_links(text) {
            match resolve(parent(file), target) {
                // a target starting with ../ was named by the rule above
                None if target.starts_with("../") => {}
                None => find(at, format!("link `{target}` climbs out of the repository")),
                Some(p) if !tracked.exists(&p) => {
                    find(at, format!("link `{target}` ({p}) is not a tracked file or folder"));
                }
                Some(_) => {}
            }
        }
    }
    let lines: Vec<&str> = text.lines().collect();
    out.retain(|f| f.line < 2 || !lines.get(f.line - 2).is_some_and(|l| l.contains(ALLOW)));
    out.sort_by_key(|f| f.line);
    out
}

/// The local targets of `[text](target)` links outside code fences, with
/// their byte offsets; web, mail and in-page links are left out.
fn markdown_links(text: &str) -> Vec<(usize, &str)> {
    let mut links = Vec::new();
    let mut fenced = false;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            for (i, _) in line.match_indices("](") {
                let rest = &line[i + 2..];
                let Some(close) = rest.find(')') else {
                    continue;
                };
                // drop a title (`(path "title")`) and an anchor
                let target = rest[..close].split_whitespace().next().unwrap_or("");
                let target = target.trim_start_matches('<').trim_end_matches('>');
                let target = target.split('#').next().unwrap_or("");
                let external = ["http://", "https://", "mailto:"].iter().any(|s| target.starts_with(s));
                if !target.is_empty() && !external {
                    links.push((offset + i + 2, target));
                }
            }
        }
        offset += line.len();
    }
    links
}

/// The tracked files of the checkout at `root`.
fn ls_files(root: &Path) -> Result<Vec<String>> {
    let out = Command::new("git")
        .current_dir(root)
        .args(["ls-files", "-z"])
        .output()
        .context("paths: running `git ls-files`")?;
    if !out.status.success() {
        bail!(
            "paths: `git ls-files` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let list = String::from_utf8(out.stdout).context("paths: `git ls-files` printed a path that is not UTF-8")?;
    Ok(list.split('\0').filter(|p| !p.is_empty()).map(str::to_owned).collect())
}

/// Every finding in the tracked text files of the checkout at `root`
/// (binary and non-UTF-8 files are skipped; a tracked file deleted from the
/// work tree is skipped too).
pub(crate) fn findings(root: &Path) -> Result<Vec<Finding>> {
    let files = ls_files(root)?;
    let tracked = Tracked::new(files.iter().cloned());
    let mut all = Vec::new();
    for f in &files {
        let bytes = match std::fs::read(root.join(f)) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e).with_context(|| format!("paths: reading {f}")),
        };
        if bytes.contains(&0) {
            continue;
        }
        if let Ok(text) = std::str::from_utf8(&bytes) {
            all.extend(check(&tracked, f, text));
        }
    }
    Ok(all)
}

/// Fails naming every finding.
pub(crate) fn run(root: &Path) -> Result<()> {
    let found = findings(root)?;
    if found.is_empty() {
        println!("paths: every path the tracked files name is in the repository and exists");
        return Ok(());
    }
    for f in &found {
        eprintln!("{f}");
    }
    bail!(
        "paths: {} path(s) outside the repository or to no tracked file (listed above)",
        found.len()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    // Bad paths again in pieces, and pages with names the repository does not
    // have, so that this file names no bad path itself.
    const D: &str = "docs";
    const A: &str = "assets";
    const W: &str = "/work";
    // the repository's own pages, as the messages name them
    const FACTS: &str = concat!("docs", "/", "cell-facts", ".md");
    const DESIGN: &str = concat!("docs", "/", "design", ".md");

    fn repo() -> Tracked {
        Tracked::new([
            "README.md".to_owned(),
            format!("{D}/guide.md"),
            format!("{D}/facts.md"),
            format!("{D}/shot.png"),
            format!("{A}/cell/paper.toml"),
            format!("{A}/cameras/front.toml"),
            "fuzz/Cargo.toml".to_owned(),
            "host/src/gripper/registers.rs".to_owned(),
        ])
    }

    fn problems(file: &str, text: &str) -> Vec<String> {
        check(&repo(), file, text).iter().map(ToString::to_string).collect()
    }

    #[test]
    fn paths_out_of_the_repository_are_named_with_file_and_line() {
        let up = "../".repeat(3);
        let text = format!(
            "# a comment\n# see {up}{REFERENCE_DIR}/sheet\n# after {PAPER_TEXT} section 3.1\n\
             cp {W}/shared/x .\n//! ({})\n",
            OUTSIDE_DOCS[0]
        );
        let p = problems("assets/cell/paper.toml", &text);
        assert_eq!(
            p,
            [
                format!("assets/cell/paper.toml:2: `{REFERENCE_DIR}` is outside the repository: cite {FACTS}"),
                format!("assets/cell/paper.toml:2: `{up}{REFERENCE_DIR}/sheet` climbs out of the repository"),
                format!(
                    "assets/cell/paper.toml:3: `{PAPER_TEXT}` is outside the repository: cite the paper (Zhou et al., its title)"
                ),
                format!("assets/cell/paper.toml:4: `{W}/shared/x`: an absolute path outside the repository"),
                format!(
                    "assets/cell/paper.toml:5: `{}` is not in the repository (the design is {DESIGN})",
                    OUTSIDE_DOCS[0]
                ),
            ]
        );
    }

    #[test]
    fn relative_paths_that_stay_inside_and_paths_within_a_word_pass() {
        // fuzz/ is one deep, so ../shared is the repository's shared/ crate
        assert!(problems("fuzz/Cargo.toml", "twinarm-shared = { path = \"../shared\" }\n").is_empty());
        // a path that merely contains the work folder's name is not absolute
        assert!(problems("README.md", &format!("see net{W}/x and the {D}/ folder\n")).is_empty());
    }

    #[test]
    fn mentions_of_missing_docs_and_assets_fail_and_existing_ones_pass() {
        let text = format!(
            "See {D}/guide.md, {D}/missing.md and `{A}/cell/paper.toml`.\n\
             Loaded from {A}/cell/gone.toml; ml-agents/{D}/Training.md is theirs;\n\
             {A}/cameras/*.toml and {A}/robot/*.toml\n"
        );
        let p = problems("host/src/gripper/registers.rs", &text);
        assert_eq!(
            p,
            [
                format!("host/src/gripper/registers.rs:1: `{D}/missing.md` is not a tracked file or folder"),
                format!("host/src/gripper/registers.rs:2: `{A}/cell/gone.toml` is not a tracked file or folder"),
                format!("host/src/gripper/registers.rs:3: `{A}/robot/*.toml` is not a tracked file or folder"),
            ]
        );
    }

    #[test]
    fn a_page_named_without_a_path_that_leads_to_it_fails() {
        let text = format!(
            "// the map of facts.md; see {D}/facts.md, or reference/facts.md\n\
             // their-facts.md and facts.md.bak are other files; https://x.org/{D}/facts.md is theirs\n"
        );
        let p = problems("host/src/gripper/registers.rs", &text);
        assert_eq!(
            p,
            [
                format!("host/src/gripper/registers.rs:1: `facts.md` does not lead to {D}/facts.md: name it so"),
                format!(
                    "host/src/gripper/registers.rs:1: `reference/facts.md` does not lead to {D}/facts.md: name it so"
                ),
            ]
        );
        // from a page beside it, the bare name leads to it
        assert!(problems(&format!("{D}/guide.md"), "see facts.md\n").is_empty());
    }

    #[test]
    fn markdown_links_resolve_from_the_file_outside_code_fences() {
        let text = "[guide](guide.md), [facts](facts.md#the-cell \"title\"), [web](https://x.org/a.md)\n\
                    [top](../README.md) [gone](gone.md) ![shot](shot.png) [out](../../x.md)\n\
                    ```\n[not a link](nowhere.md)\n```\n[here](#sources)\n";
        let p = problems(&format!("{D}/guide.md"), text);
        assert_eq!(
            p,
            [
                format!("{D}/guide.md:2: `../../x.md` climbs out of the repository"),
                format!("{D}/guide.md:2: link `gone.md` ({D}/gone.md) is not a tracked file or folder"),
            ]
        );
        // the same link from the root leads elsewhere
        assert_eq!(
            problems("README.md", "[guide](guide.md)\n"),
            [
                format!("README.md:1: `guide.md` does not lead to {D}/guide.md: name it so"),
                "README.md:1: link `guide.md` (guide.md) is not a tracked file or folder".to_owned(),
            ]
        );
    }

    #[test]
    fn a_marked_line_is_let_through_and_only_that_line() {
        let up = "../".repeat(4);
        let text = format!("// {ALLOW}: a traversal the server refuses\nget('{up}etc/x');\nget('{up}etc/y');\n");
        let p = problems("ui/tests/browser.mjs", &text);
        assert_eq!(
            p,
            [format!(
                "ui/tests/browser.mjs:3: `{up}etc/y` climbs out of the repository"
            )]
        );
    }

    #[test]
    fn globs_match_within_one_component() {
        assert!(glob("a/c/*.toml", "a/c/front.toml"));
        assert!(!glob("a/*.toml", "a/c/front.toml"));
        assert!(glob("a*b*c", "aXbYc"));
        assert!(!glob("a*b", "a/b"));
    }

    #[test]
    fn the_tracked_files_name_only_paths_in_the_repository() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let found = findings(root).unwrap();
        let listed: Vec<String> = found.iter().map(ToString::to_string).collect();
        assert!(
            listed.is_empty(),
            "paths outside the repository or to no tracked file:\n{}",
            listed.join("\n")
        );
    }
}

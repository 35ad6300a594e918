//! `cargo xtask figures`: re-measures the rows of `docs/figures.md` from their
//! commands. Each row is `| figure | value | command | machine | commit |`; a
//! command cell whose first backticked span starts with `cargo ` or
//! `target/` (and holds no placeholder such as `...` or `[`) is runnable.
//! Each runnable command runs once, in the workspace root, and its output is
//! printed under the stored values of every row that names it; the other rows
//! are listed with how their figure is read. The file is not rewritten: the
//! new values are for a person to compare and copy.

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

/// One row of the figures table.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Row {
    /// 1-based row number in the table.
    pub(crate) number: usize,
    pub(crate) figure: String,
    pub(crate) value: String,
    pub(crate) command: String,
    pub(crate) machine: String,
    pub(crate) commit: String,
}

impl Row {
    /// The runnable command of the row, if it has one.
    pub(crate) fn runnable(&self) -> Option<String> {
        let start = self.command.find('`')? + 1;
        let len = self.command[start..].find('`')?;
        let cmd = self.command[start..start + len].trim();
        let runnable = (cmd.starts_with("cargo ") || cmd.starts_with("target/"))
            && !cmd.contains("...")
            && !cmd.contains('[')
            && !cmd.contains("DIR")
            && !cmd.contains(" F");
        runnable.then(|| cmd.to_string())
    }
}

/// Splits a Markdown table line on the `|` that are not escaped.
fn cells(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut prev = ' ';
    for ch in line.trim().trim_start_matches('|').chars() {
        if ch == '|' && prev != '\\' {
            out.push(cur.trim().to_string());
            cur.clear();
        } else {
            cur.push(ch);
        }
        prev = ch;
    }
    out
}

/// The rows of the table in `text` (the one whose header starts `| figure | value | command | machine | commit |`).
pub(crate) fn parse(text: &str) -> Result<Vec<Row>> {
    let mut lines = text
        .lines()
        .skip_while(|l| !l.starts_with("| figure | value | command | machine | commit |"));
    if lines.next().is_none() {
        bail!("no `| figure | value | command | machine | commit |` table");
    }
    let mut rows = Vec::new();
    for (i, line) in lines.skip(1).take_while(|l| l.starts_with('|')).enumerate() {
        let c = cells(line);
        if c.len() != 5 {
            bail!("table row {} has {} cells, not 5: {line}", i + 1, c.len());
        }
        rows.push(Row {
            number: i + 1,
            figure: c[0].clone(),
            value: c[1].clone(),
            command: c[2].clone(),
            machine: c[3].clone(),
            commit: c[4].clone(),
        });
    }
    Ok(rows)
}

/// Runs the rows' commands (`rows`: the 1-based rows to run; empty: all) and prints each output beside the stored values.
pub(crate) fn run(root: &Path, list: bool, only: &[usize]) -> Result<()> {
    let path = root.join("docs/figures.md");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let rows = parse(&text).with_context(|| format!("{}", path.display()))?;
    if let Some(bad) = only.iter().find(|n| **n == 0 || **n > rows.len()) {
        bail!("--row {bad}: {} has rows 1 to {}", path.display(), rows.len());
    }
    let chosen: Vec<&Row> = rows
        .iter()
        .filter(|r| only.is_empty() || only.contains(&r.number))
        .collect();
    if list {
        for r in &chosen {
            let how = r
                .runnable()
                .map_or_else(|| format!("read: {}", r.command), |c| format!("runs: {c}"));
            println!("{:>3} | {} | {} | {how}", r.number, r.figure, r.value);
        }
        return Ok(());
    }
    let mut commands: Vec<String> = Vec::new();
    for r in &chosen {
        if let Some(c) = r.runnable()
            && !commands.contains(&c)
        {
            commands.push(c);
        }
    }
    for r in chosen.iter().filter(|r| r.runnable().is_none()) {
        println!(
            "row {} is not runnable ({}): {} = {}",
            r.number, r.command, r.figure, r.value
        );
    }
    let mut failed = Vec::new();
    for c in &commands {
        println!("\nxtask figures: ==> {c}");
        for r in chosen.iter().filter(|r| r.runnable().as_deref() == Some(c)) {
            println!(
                "  stored, row {}: {} = {} ({}, {})",
                r.number, r.figure, r.value, r.machine, r.commit
            );
        }
        let out = Command::new("sh")
            .current_dir(root)
            .arg("-c")
            .arg(c)
            .output()
            .with_context(|| format!("cannot start `{c}`"))?;
        println!("  measured now (exit {}):", out.status.code().unwrap_or(-1));
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            println!("    {line}");
        }
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let lines: Vec<&str> = err.lines().collect();
            for line in &lines[lines.len().saturating_sub(10)..] {
                println!("    stderr: {line}");
            }
            failed.push(c.clone());
        }
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} commands failed: {}",
            failed.len(),
            commands.len(),
            failed.join("; ")
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn the_committed_figures_parse_and_their_runnable_commands_are_whole() {
        let text = std::fs::read_to_string(crate::workspace_root().join("docs/figures.md")).unwrap();
        let rows = parse(&text).unwrap();
        assert!(rows.len() > 20, "{}", rows.len());
        for r in &rows {
            assert!(
                !r.machine.is_empty() && !r.command.is_empty(),
                "row {} lacks a command or machine",
                r.number
            );
            assert!(r.commit.len() >= 7, "row {} lacks its commit", r.number);
        }
        let ik = rows
            .iter()
            .find(|r| r.figure.starts_with("IK median solve time"))
            .unwrap();
        assert_eq!(
            ik.runnable().as_deref(),
            Some("cargo run --release -p twinarm-host -- bench ik --samples 10000")
        );
        let page = rows.iter().find(|r| r.command.starts_with("the recording")).unwrap();
        assert_eq!(page.runnable(), None);
    }

    #[test]
    fn a_row_with_the_wrong_number_of_cells_is_refused_by_number() {
        let text = "| figure | value | command | machine | commit |\n|---|---|---|---|---|\n| a | 1 | `cargo x` | m | abcdef0 |\n| b | 2 | m |\n";
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("3 cells"), "{e}");
        let escaped = "| figure | value | command | machine | commit |\n|---|---|---|---|---|\n| a \\| b | 1 | `cargo x` | m | abcdef0 |\n";
        assert_eq!(parse(escaped).unwrap()[0].figure, "a \\| b");
    }
}

//! No doc, source, script or test file of the repository holds an absolute path of the machine it was
//! written on (a home folder, `/root`, or the `/work` tree the project was developed in): such a path works
//! nowhere else, and the docs promise `../shared/data` paths from a checkout beside the data.
//!
//! Absolute paths that are the same on every machine (`/usr/bin/ffmpeg`, `/dev/null`, `/proc/self/stat`)
//! are not what this looks for, so they need no exception. A file that must hold one of the flagged kind
//! (none does today) is listed in [`ALLOWED`] with the exact text it may hold and why; every entry must
//! still be found, so the list cannot go stale.

use crate::common;
use std::path::{Path, PathBuf};

/// `(file relative to the repository root, the exact text allowed there)`.
const ALLOWED: &[(&str, &str)] = &[];

/// The folders and top-level files scanned: everything the repository tracks except its data fixtures'
/// binaries (decided by extension below).
const ROOTS: &[&str] = &[
    "README.md",
    "Cargo.toml",
    ".ci",
    "docs",
    "src",
    "tests",
    "scripts",
    "examples",
    "benches",
];

/// Text files by extension (and extension-less scripts such as `.ci/run`).
fn is_text(p: &Path) -> bool {
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) => matches!(
            e,
            "md" | "rs"
                | "sh"
                | "py"
                | "toml"
                | "txt"
                | "yml"
                | "yaml"
                | "json"
                | "ini"
                | "csv"
                | "seqmap"
                | "html"
        ),
        None => true,
    }
}

fn walk(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for e in entries {
            walk(&e, out);
        }
    } else if p.is_file() && is_text(p) {
        out.push(p.to_path_buf());
    }
}

/// The flagged prefixes, spelled in pieces so that this file does not hold them itself.
fn flagged() -> Vec<String> {
    ["work", "root", "home", "Users"]
        .iter()
        .map(|d| format!("/{d}/"))
        .collect()
}

/// Where `line` holds a flagged prefix as the start of an absolute path (not inside a relative path such
/// as `shared/work/x` or a URL's path such as `github.com/owner/home/...`).
fn hits(line: &str, prefixes: &[String]) -> Vec<usize> {
    let mut v = Vec::new();
    for pre in prefixes {
        let mut from = 0;
        while let Some(k) = line[from..].find(pre.as_str()) {
            let at = from + k;
            let before = line[..at].chars().next_back();
            // An absolute path starts the line or follows a space, quote, bracket, `=`, `:` or backtick.
            if before.is_none_or(|c| " \t\"'`([{=:,<>|".contains(c)) {
                v.push(at);
            }
            from = at + 1;
        }
    }
    v
}

#[test]
fn the_prefix_rule_by_hand() {
    let p = flagged();
    let w = format!("/{}/", "work");
    assert_eq!(hits(&format!("cd {w}main"), &p), [3]);
    assert_eq!(hits(&format!("{w}x"), &p), [0]);
    assert_eq!(hits(&format!("--video={w}x `{w}y`"), &p), [8, 17]);
    assert!(hits(&format!("../shared{w}x"), &p).is_empty());
    assert!(hits("https://github.com/a/home/b /usr/bin/ffmpeg /dev/null", &p).is_empty());
}

#[test]
fn no_file_holds_a_machine_path() {
    let root = common::repo_dir();
    let mut files = Vec::new();
    for r in ROOTS {
        walk(&root.join(r), &mut files);
    }
    assert!(
        files.len() > 100,
        "only {} files found under {}",
        files.len(),
        root.display()
    );
    let prefixes = flagged();
    let mut found = Vec::new();
    let mut allowed_seen = vec![false; ALLOWED.len()];
    for f in &files {
        let rel = f
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let Ok(text) = std::fs::read_to_string(f) else {
            continue; // not UTF-8: not a text file after all
        };
        for (n, line) in text.lines().enumerate() {
            if hits(line, &prefixes).is_empty() {
                continue;
            }
            match ALLOWED
                .iter()
                .position(|(file, allowed)| *file == rel && line.contains(allowed))
            {
                Some(k) => allowed_seen[k] = true,
                None => found.push(format!("{rel}:{}: {}", n + 1, line.trim())),
            }
        }
    }
    assert!(
        found.is_empty(),
        "absolute paths of one machine (use ../shared/data, $KESTREL_PYTHON, a relative path, or list \
         the text in ALLOWED with the reason):\n{}",
        found.join("\n")
    );
    for (k, seen) in allowed_seen.iter().enumerate() {
        assert!(seen, "ALLOWED entry {:?} is no longer needed", ALLOWED[k]);
    }
}

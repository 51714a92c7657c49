//! `src/lookback/` has no import cycles: its files form layers (the order of `src/lookback/mod.rs`'s
//! docs), and a file names only files of lower layers, through their module path (`super::frames::X`,
//! `crate::lookback::frames::X`), never through a name `mod.rs` re-exports (whose file could be any).
//! Every path in a file's code counts (`use` lines, and paths written in place); comments and the
//! `#[cfg(test)]` module do not.

use crate::common;

use std::collections::BTreeSet;

/// Lowest first; the files of one layer do not use each other.
const LAYERS: &[&[&str]] = &[
    &["mode", "clock", "detectors"],
    &["params", "faults"],
    &["frames"],
    &["track"],
    &["core"],
    &["published", "plus", "baselines"],
    &["engine"],
    &["output", "worker", "live"],
    &["virtual_clock", "real_time"],
    &["run"],
    &["sweep"],
    &["demo"],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The code of a file without comments, string contents and its `#[cfg(test)]` modules.
fn code(src: &str) -> String {
    let mut out = String::with_capacity(src.len());
    let b = src.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            i += 2;
            while i < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else if b[i..].starts_with(b"'\"'") {
            // The quote character itself.
            i += 3;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i..].starts_with(b"#[cfg(test)]") {
            // Skip the item: up to its matching closing brace.
            let mut depth = 0usize;
            while i < b.len() {
                match b[i] {
                    b'{' => depth += 1,
                    b'}' => {
                        depth -= 1;
                        if depth == 0 {
                            i += 1;
                            break;
                        }
                    }
                    b';' if depth == 0 => {
                        i += 1;
                        break;
                    }
                    _ => {}
                }
                i += 1;
            }
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

fn ident(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The first segment after every `super::` and `crate::lookback::` in `code`, with the groups of a
/// `use super::{a::X, b::Y}` expanded.
fn lookback_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    for prefix in ["super::", "crate::lookback::"] {
        let mut rest = code;
        while let Some(at) = rest.find(prefix) {
            // `crate::lookback::` also contains no `super::`; skip a `super::` that is part of a longer path.
            let before = rest[..at].chars().last();
            rest = &rest[at + prefix.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let tail = rest.trim_start();
            if let Some(group) = tail.strip_prefix('{') {
                let end = group.find('}').unwrap_or(group.len());
                for item in group[..end].split(',') {
                    let name = ident(item.trim());
                    if !name.is_empty() {
                        out.push(name.to_string());
                    }
                }
            } else {
                out.push(ident(tail).to_string());
            }
        }
    }
    out
}

/// Every violation of the layer order among `files` (`(module, source)`), as messages.
fn violations(files: &[(String, String)]) -> Vec<String> {
    let mut bad = Vec::new();
    for (module, src) in files {
        if module == "mod" {
            // mod.rs only declares the files and re-exports their items.
            for line in code(src).lines().map(str::trim).filter(|l| !l.is_empty()) {
                let ok = line.starts_with("mod ")
                    || line.starts_with("pub mod ")
                    || line.starts_with("pub use ")
                    || !line.contains(|c: char| c.is_alphanumeric());
                let continued = line.ends_with(',') || line.ends_with("};") || line.ends_with('{');
                if !ok && !continued {
                    bad.push(format!(
                        "mod.rs holds more than declarations and re-exports: {line:?}"
                    ));
                }
            }
            continue;
        }
        let Some(mine) = layer(module) else {
            bad.push(format!(
                "{module}.rs is in no layer of tests/lookback/layers.rs"
            ));
            continue;
        };
        let used: BTreeSet<String> = lookback_paths(&code(src)).into_iter().collect();
        for name in used {
            match layer(&name) {
                Some(theirs) if theirs < mine => {}
                Some(theirs) => bad.push(format!(
                    "{module}.rs (layer {}) uses {name}.rs (layer {}): a file may use only files of lower \
                     layers",
                    mine + 1,
                    theirs + 1
                )),
                None => bad.push(format!(
                    "{module}.rs uses `{name}` through the module root: name the file it lives in \
                     (`super::<file>::{name}`)"
                )),
            }
        }
    }
    bad
}

fn lookback_files() -> Vec<(String, String)> {
    let dir = common::repo_dir().join("src/lookback");
    let mut files: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .map(|p| {
            let module = p.file_stem().unwrap().to_string_lossy().into_owned();
            (module, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn every_file_uses_only_lower_layers() {
    let files = lookback_files();
    assert!(files.len() >= 18, "{} files in src/lookback", files.len());
    let bad = violations(&files);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn an_upward_or_sideways_import_is_caught() {
    let files = lookback_files();
    let with = |module: &str, line: &str| -> Vec<String> {
        let mut f = files.clone();
        let (_, src) = f.iter_mut().find(|(m, _)| m == module).unwrap();
        src.insert_str(0, line);
        violations(&f)
    };
    // The engine core reaching up to the engine, a mode to another mode, the frames through the root,
    // and a grouped import with one upward item.
    assert_eq!(with("core", "use super::engine::Engine;\n").len(), 1);
    assert_eq!(with("plus", "use super::published::step;\n").len(), 1);
    assert_eq!(with("frames", "use super::Engine;\n").len(), 1);
    let v = with("track", "use super::{mode::Mode, sweep::sweep};\n");
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(
        v[0].contains("track.rs (layer 4) uses sweep.rs (layer 11)"),
        "{v:?}"
    );
    // A path written in place counts as much as a `use` line; a comment does not.
    assert_eq!(
        with("params", "fn f() { crate::lookback::run::run; }\n").len(),
        1
    );
    assert!(with("params", "// super::demo::run_demo\n").is_empty());
    // A new file must be placed in a layer.
    let mut f = files.clone();
    f.push(("extra".into(), String::new()));
    assert_eq!(violations(&f).len(), 1);
}

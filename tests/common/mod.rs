//! Shared helpers for the integration tests: where the shared data lives, and skipping politely.
//!
//! Tests that need `../shared/data` (or a Python tool) call [`data_dir`] / [`python`]; when the data is
//! absent they print why and return early, unless `KESTREL_REQUIRE_DATA=1` (set by `.ci/run`), in which
//! case they fail.
#![allow(dead_code)]

use std::path::PathBuf;

fn required() -> bool {
    std::env::var("KESTREL_REQUIRE_DATA").is_ok_and(|v| v == "1")
}

/// The repository root. Read at run time (cargo sets it for every test process), so that a test binary
/// reused from a build cache made in another checkout still looks beside *this* checkout; the compile-time
/// value is the fallback for a binary run by hand.
pub fn repo_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The shared data root: `$KESTREL_SHARED_DATA`, else `<repo>/../shared/data`. `None` (with a printed
/// reason) when it is missing; a panic instead when `KESTREL_REQUIRE_DATA=1`.
pub fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("KESTREL_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_dir().join("../shared/data"));
    if dir.join("MANIFEST.md").is_file() {
        return Some(dir);
    }
    skip(&format!("shared data not found at {}", dir.display()));
    None
}

/// A path under the data root, or `None` (skipping) when the root or the path is missing.
pub fn data(rel: &str) -> Option<PathBuf> {
    let p = data_dir()?.join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip(&format!("{} is missing", p.display()));
        None
    }
}

/// The Python interpreter with the cross-check packages (`$KESTREL_PYTHON`, set by `.ci/run` to its venv).
pub fn python() -> Option<PathBuf> {
    match std::env::var_os("KESTREL_PYTHON") {
        Some(p) if PathBuf::from(&p).exists() => Some(PathBuf::from(p)),
        _ => {
            skip("KESTREL_PYTHON is not set (run .ci/run to create the cross-check venv)");
            None
        }
    }
}

/// Prints a skip reason, or panics with it when data is required.
pub fn skip(reason: &str) {
    if required() {
        panic!("KESTREL_REQUIRE_DATA=1 but {reason}");
    }
    eprintln!("SKIPPED: {reason}");
}

/// A fresh temporary directory under the target dir, removed and recreated.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

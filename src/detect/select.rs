//! Which runtime `--backend auto` (and `--backend ort`) uses: onnxruntime when its shared library can be
//! found, tract otherwise.
//!
//! The library is looked for, in order, at `ORT_DYLIB_PATH`, then in the Python environment of each
//! interpreter in [`OrtSearch::pythons`] (`KESTREL_PYTHON`, `$VIRTUAL_ENV/bin/python`, the first `python3`
//! on `PATH`): `<prefix>/lib/python3*/{site,dist}-packages/onnxruntime/capi/libonnxruntime.so*`, where
//! `<prefix>` is the directory above the interpreter's `bin/` — a venv's own directory, since a venv's
//! interpreter is a link that is deliberately not followed. No interpreter is run: finding the file is
//! enough, and the library's own version check happens when it is loaded.
//!
//! [`resolve_backend`] takes the environment as an argument ([`OrtSearch`]) rather than reading it, so the
//! choice is tested for given paths; [`OrtSearch::from_env`] reads the process environment once per load.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use super::Backend;
use crate::{Error, Result};

/// Where onnxruntime's library may be: the environment [`resolve_backend`] decides from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct OrtSearch {
    /// `ORT_DYLIB_PATH` (an empty value counts as unset).
    pub ort_dylib_path: Option<PathBuf>,
    /// Python interpreters whose environments may hold the `onnxruntime` wheel, searched in order.
    pub pythons: Vec<PathBuf>,
}

impl OrtSearch {
    /// The process environment: `ORT_DYLIB_PATH`, and the interpreters `KESTREL_PYTHON`,
    /// `$VIRTUAL_ENV/bin/python` and the first `python3` on `PATH`.
    pub fn from_env() -> Self {
        let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
        OrtSearch::from_vars(
            var("ORT_DYLIB_PATH"),
            var("KESTREL_PYTHON"),
            var("VIRTUAL_ENV"),
            var("PATH"),
        )
    }

    /// [`OrtSearch::from_env`] from the given variable values (`None` = unset).
    pub fn from_vars(
        ort_dylib_path: Option<OsString>,
        kestrel_python: Option<OsString>,
        virtual_env: Option<OsString>,
        path: Option<OsString>,
    ) -> Self {
        let mut pythons: Vec<PathBuf> = Vec::new();
        pythons.extend(kestrel_python.map(PathBuf::from));
        pythons.extend(virtual_env.map(|v| PathBuf::from(v).join("bin").join("python")));
        if let Some(path) = path {
            let on_path = std::env::split_paths(&path)
                .map(|d| d.join("python3"))
                .find(|p| p.is_file());
            pythons.extend(on_path);
        }
        OrtSearch {
            ort_dylib_path: ort_dylib_path.map(PathBuf::from),
            pythons,
        }
    }

    /// The onnxruntime library, with where it was found (`ORT_DYLIB_PATH` or the interpreter); or why none
    /// was found.
    pub fn find(&self) -> std::result::Result<(PathBuf, String), String> {
        if let Some(p) = &self.ort_dylib_path {
            return if p.is_file() {
                Ok((p.clone(), "ORT_DYLIB_PATH".to_string()))
            } else {
                Err(format!(
                    "ORT_DYLIB_PATH={} is not a file; point it at libonnxruntime.so",
                    p.display()
                ))
            };
        }
        for py in &self.pythons {
            if let Some(lib) = python_onnxruntime(py) {
                return Ok((lib, format!("the Python environment of {}", py.display())));
            }
        }
        let searched = if self.pythons.is_empty() {
            "no Python interpreter (KESTREL_PYTHON, VIRTUAL_ENV, python3 on PATH)".to_string()
        } else {
            let list: Vec<String> = self
                .pythons
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            format!(
                "no onnxruntime wheel in the environment of {}",
                list.join(", ")
            )
        };
        Err(format!("ORT_DYLIB_PATH is unset and {searched}"))
    }
}

/// `libonnxruntime.so*` of the `onnxruntime` package in the environment of interpreter `python`, if any:
/// the first by name of the matches, as `ls | head -1` in `.ci/run` picks.
fn python_onnxruntime(python: &Path) -> Option<PathBuf> {
    let prefix = python.parent()?.parent()?;
    let mut found = Vec::new();
    for lib in [prefix.join("lib"), prefix.join("local").join("lib")] {
        let Ok(entries) = std::fs::read_dir(&lib) else {
            continue;
        };
        let mut versions: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with("python3"))
            .map(|e| e.path())
            .collect();
        versions.sort();
        for v in versions {
            for packages in ["site-packages", "dist-packages"] {
                let capi = v.join(packages).join("onnxruntime").join("capi");
                let Ok(files) = std::fs::read_dir(&capi) else {
                    continue;
                };
                let mut libs: Vec<PathBuf> = files
                    .filter_map(|e| e.ok())
                    .filter(|e| {
                        e.file_name()
                            .to_string_lossy()
                            .starts_with("libonnxruntime.so")
                    })
                    .map(|e| e.path())
                    .filter(|p| p.is_file())
                    .collect();
                libs.sort();
                found.extend(libs.into_iter().next());
            }
        }
    }
    found.into_iter().next()
}

/// The runtime a load uses: what [`resolve_backend`] chose and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BackendChoice {
    /// What was asked for (`Auto`, `Tract` or `Ort`).
    pub requested: Backend,
    /// What runs: `Tract` or `Ort`, never `Auto`.
    pub backend: Backend,
    /// onnxruntime's library, for `Ort`.
    pub library: Option<PathBuf>,
    /// Why, in words, for `Auto` (e.g. `onnxruntime found at ORT_DYLIB_PATH=...`); empty otherwise.
    pub reason: String,
}

impl BackendChoice {
    /// One line saying what runs: `tract`, `ort`, or for `auto` `auto: ort (reason)`.
    pub fn describe(&self) -> String {
        if self.requested == Backend::Auto {
            format!("auto: {} ({})", self.backend.name(), self.reason)
        } else {
            self.backend.name().to_string()
        }
    }
}

/// Resolves `requested` in environment `search`, for a build with (`ort_compiled`) or without the `ort`
/// feature. `Auto` is `Ort` when the build has it and its library is found, `Tract` otherwise; `Ort` needs
/// the library (an error saying how to get one); `Tract` is itself.
pub fn resolve_backend(
    requested: Backend,
    search: &OrtSearch,
    ort_compiled: bool,
) -> Result<BackendChoice> {
    let choice = |backend, library, reason: String| BackendChoice {
        requested,
        backend,
        library,
        reason,
    };
    match requested {
        Backend::Tract => Ok(choice(Backend::Tract, None, String::new())),
        Backend::Ort => {
            if !ort_compiled {
                return Err(Error::config(
                    "--backend ort: this kestrel was built without the `ort` feature; rebuild with \
                     `cargo build --release --features ort` and set ORT_DYLIB_PATH to libonnxruntime.so",
                ));
            }
            match search.find() {
                Ok((lib, _)) => Ok(choice(Backend::Ort, Some(lib), String::new())),
                Err(why) => Err(Error::config(format!(
                    "--backend ort needs onnxruntime's library: {why}. Install it with `pip install \
                     onnxruntime` in that environment, or set ORT_DYLIB_PATH=$(python -c 'import onnxruntime, \
                     glob, os; print(glob.glob(os.path.join(os.path.dirname(onnxruntime.__file__), \"capi\", \
                     \"libonnxruntime.so*\"))[0])')"
                ))),
            }
        }
        Backend::Auto => {
            if !ort_compiled {
                return Ok(choice(
                    Backend::Tract,
                    None,
                    "this build has no `ort` feature".to_string(),
                ));
            }
            match search.find() {
                Ok((lib, from)) => {
                    let reason = format!("onnxruntime {} from {from}", lib.display());
                    Ok(choice(Backend::Ort, Some(lib), reason))
                }
                Err(why) => Ok(choice(Backend::Tract, None, why)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake interpreter `<root>/<venv>/bin/python` with, when `lib` is given, that file in its
    /// environment's onnxruntime package.
    fn venv(root: &Path, venv: &str, site: &str, lib: Option<&str>) -> PathBuf {
        let prefix = root.join(venv);
        std::fs::create_dir_all(prefix.join("bin")).unwrap();
        let py = prefix.join("bin").join("python");
        std::fs::write(&py, b"").unwrap();
        let capi = prefix.join(site).join("onnxruntime").join("capi");
        std::fs::create_dir_all(&capi).unwrap();
        if let Some(lib) = lib {
            std::fs::write(capi.join(lib), b"").unwrap();
        }
        py
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kestrel-select-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn auto_prefers_ort_dylib_path_then_the_python_environments_in_order() {
        let root = scratch("order");
        let empty = venv(&root, "empty", "lib/python3.11/site-packages", None);
        let with = venv(
            &root,
            "with",
            "lib/python3.12/site-packages",
            Some("libonnxruntime.so.1.20.1"),
        );
        let explicit = root.join("libonnxruntime.so.custom");
        std::fs::write(&explicit, b"").unwrap();

        // ORT_DYLIB_PATH wins over an environment that has the wheel.
        let s = OrtSearch {
            ort_dylib_path: Some(explicit.clone()),
            pythons: vec![with.clone()],
        };
        let c = resolve_backend(Backend::Auto, &s, true).unwrap();
        assert_eq!(c.backend, Backend::Ort);
        assert_eq!(c.library.as_deref(), Some(explicit.as_path()));
        assert!(c.reason.contains("ORT_DYLIB_PATH"), "{}", c.reason);

        // No ORT_DYLIB_PATH: the first environment holding the wheel, past one that does not.
        let s = OrtSearch {
            ort_dylib_path: None,
            pythons: vec![empty.clone(), with.clone()],
        };
        let c = resolve_backend(Backend::Auto, &s, true).unwrap();
        assert_eq!(c.backend, Backend::Ort);
        let lib = root
            .join("with/lib/python3.12/site-packages/onnxruntime/capi/libonnxruntime.so.1.20.1");
        assert_eq!(c.library.as_deref(), Some(lib.as_path()));
        assert!(
            c.reason.contains(&with.display().to_string()),
            "{}",
            c.reason
        );
        assert!(c.describe().starts_with("auto: ort ("), "{}", c.describe());
        // `--backend ort` finds the same library.
        let o = resolve_backend(Backend::Ort, &s, true).unwrap();
        assert_eq!(o.library.as_deref(), Some(lib.as_path()));
        assert_eq!(o.describe(), "ort");

        // Debian's dist-packages under local/ count too.
        let deb = venv(
            &root,
            "deb",
            "local/lib/python3.11/dist-packages",
            Some("libonnxruntime.so.1.19.0"),
        );
        let s = OrtSearch {
            ort_dylib_path: None,
            pythons: vec![deb],
        };
        assert_eq!(
            resolve_backend(Backend::Auto, &s, true).unwrap().backend,
            Backend::Ort
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn auto_falls_back_to_tract_saying_why() {
        let root = scratch("fallback");
        let empty = venv(&root, "empty", "lib/python3.11/site-packages", None);
        let s = OrtSearch {
            ort_dylib_path: None,
            pythons: vec![empty.clone()],
        };
        let c = resolve_backend(Backend::Auto, &s, true).unwrap();
        assert_eq!((c.backend, c.library.clone()), (Backend::Tract, None));
        assert!(
            c.reason.contains(&empty.display().to_string()),
            "{}",
            c.reason
        );
        assert!(
            c.describe().starts_with("auto: tract ("),
            "{}",
            c.describe()
        );
        // ...and `--backend ort` is an error naming what was searched.
        let e = resolve_backend(Backend::Ort, &s, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ORT_DYLIB_PATH is unset"), "{e}");

        // A set ORT_DYLIB_PATH that is no file: auto says so and runs tract, ort refuses.
        let s = OrtSearch {
            ort_dylib_path: Some(root.join("nothing.so")),
            pythons: vec![],
        };
        let c = resolve_backend(Backend::Auto, &s, true).unwrap();
        assert_eq!(c.backend, Backend::Tract);
        assert!(
            c.reason.contains("nothing.so is not a file"),
            "{}",
            c.reason
        );
        assert!(resolve_backend(Backend::Ort, &s, true).is_err());

        // Nothing to search at all.
        let c = resolve_backend(Backend::Auto, &OrtSearch::default(), true).unwrap();
        assert_eq!(c.backend, Backend::Tract);
        assert!(c.reason.contains("no Python interpreter"), "{}", c.reason);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn without_the_ort_feature_auto_is_tract_even_with_a_library() {
        let root = scratch("nofeature");
        let lib = root.join("libonnxruntime.so");
        std::fs::write(&lib, b"").unwrap();
        let s = OrtSearch {
            ort_dylib_path: Some(lib),
            pythons: vec![],
        };
        let c = resolve_backend(Backend::Auto, &s, false).unwrap();
        assert_eq!(c.backend, Backend::Tract);
        assert!(c.reason.contains("no `ort` feature"), "{}", c.reason);
        let e = resolve_backend(Backend::Ort, &s, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("built without the `ort` feature"), "{e}");
        assert_eq!(
            resolve_backend(Backend::Tract, &s, true).unwrap().backend,
            Backend::Tract
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn from_vars_lists_the_interpreters_in_order() {
        let root = scratch("vars");
        let bin = root.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::write(bin.join("python3"), b"").unwrap();
        let path = std::env::join_paths([root.join("nowhere"), bin.clone()]).unwrap();
        let s = OrtSearch::from_vars(
            Some("/x/libonnxruntime.so".into()),
            Some("/k/bin/python".into()),
            Some("/v".into()),
            Some(path),
        );
        assert_eq!(
            s.ort_dylib_path,
            Some(PathBuf::from("/x/libonnxruntime.so"))
        );
        assert_eq!(
            s.pythons,
            vec![
                PathBuf::from("/k/bin/python"),
                PathBuf::from("/v/bin/python"),
                bin.join("python3")
            ]
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}

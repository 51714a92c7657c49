//! `kestrel detect`, `kestrel embed` and `kestrel bench detect` end to end, on the vtest frames.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn kestrel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
}

/// A folder with links to the first `n` vtest frames (the data is never copied).
fn frames_dir(data: &Path, name: &str, n: usize) -> PathBuf {
    let dir = common::temp_dir(name);
    for k in 1..=n {
        let src = data.join(format!("video/vtest_frames/{k:06}.jpg"));
        std::os::unix::fs::symlink(&src, dir.join(format!("{k:06}.jpg"))).unwrap();
    }
    dir
}

fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn detect_writes_one_based_rows_matching_the_reference() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_dir(&data, "cli-detect-frames", 5);
    let out = common::temp_dir("cli-detect-out").join("det.txt");
    let o = kestrel()
        .args([
            "detect",
            "--arch",
            "yolox",
            "--classes",
            "person",
            "--quiet",
        ])
        .arg("--model")
        .arg(data.join("models/yolox_nano.onnx"))
        .arg("--frames")
        .arg(&frames)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    // The per-stage summary.
    for stage in ["decode", "preprocess", "inference", "postprocess"] {
        assert!(stderr.contains(stage), "{stderr}");
    }
    let ours = rows(&out);
    let reference: Vec<Vec<f64>> = rows(&data.join("reference/yolox_vtest/vtest_dets.txt"))
        .into_iter()
        .filter(|r| r[0] <= 5.0)
        .collect();
    assert_eq!(ours.len(), reference.len());
    for (a, b) in ours.iter().zip(&reference) {
        assert_eq!(a.len(), 10);
        assert_eq!(a[0], b[0]);
        assert_eq!(a[1], -1.0);
        // MOTChallenge 1-based: x + 1, y + 1 over the reference's 0-based coordinates.
        assert!((a[2] - (b[2] + 1.0)).abs() < 2e-3, "{a:?} vs {b:?}");
        assert!((a[3] - (b[3] + 1.0)).abs() < 2e-3, "{a:?} vs {b:?}");
        assert!(
            (a[4] - b[4]).abs() < 2e-3 && (a[5] - b[5]).abs() < 2e-3,
            "{a:?} vs {b:?}"
        );
        assert!((a[6] - b[6]).abs() < 1e-4, "{a:?} vs {b:?}");
    }
}

/// `kestrel lookback --model` reads frames through the same loader as `kestrel detect`, so on the same frames
/// and model it uses exactly the boxes `kestrel detect` writes (the detection files are byte-identical).
#[test]
fn lookback_with_a_model_detects_what_detect_writes() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_dir(&data, "cli-detect-lookback-frames", 4);
    let out = common::temp_dir("cli-detect-lookback-out");
    let model = data.join("models/yolox_nano.onnx");
    let o = kestrel()
        .args(["detect", "--arch", "yolox", "--quiet", "--model"])
        .arg(&model)
        .arg("--frames")
        .arg(&frames)
        .arg("--out")
        .arg(out.join("detect.txt"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = kestrel()
        .args([
            "lookback",
            "--arch",
            "yolox",
            "--quiet",
            "--modes",
            "every-frame",
            "--skips",
            "0",
            "--model",
        ])
        .arg(&model)
        .arg("--frames")
        .arg(&frames)
        .arg("--dets-out")
        .arg(out.join("lookback.txt"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let detect = std::fs::read_to_string(out.join("detect.txt")).unwrap();
    let lookback = std::fs::read_to_string(out.join("lookback.txt")).unwrap();
    // vtest: 4-7 people (and a few other objects) per frame.
    assert!(detect.lines().count() >= 16, "{detect}");
    assert_eq!(lookback, detect);
}

#[test]
fn embed_writes_npy_and_csv() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_dir(&data, "cli-embed-frames", 2);
    let dir = common::temp_dir("cli-embed-out");
    // The reference boxes of frames 1-2, 0-based as in the reference file.
    let dets = dir.join("dets.txt");
    let text: String = std::fs::read_to_string(data.join("reference/yolox_vtest/vtest_dets.txt"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("1,") || l.starts_with("2,"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&dets, &text).unwrap();
    let n = text.lines().count();
    let model = data.join("models/osnet_x0_25_msmt17.onnx");
    for ext in ["csv", "npy"] {
        let out = dir.join(format!("emb.{ext}"));
        let o = kestrel()
            .args(["embed", "--zero-based", "--quiet"])
            .arg("--model")
            .arg(&model)
            .arg("--frames")
            .arg(&frames)
            .arg("--dets")
            .arg(&dets)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        if ext == "npy" {
            let bytes = std::fs::read(&out).unwrap();
            assert_eq!(&bytes[..6], b"\x93NUMPY");
            let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
            let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
            assert!(header.contains(&format!("'shape': ({n}, 512)")), "{header}");
            assert_eq!((10 + hlen) % 64, 0);
            assert_eq!(bytes.len(), 10 + hlen + n * 512 * 4);
        } else {
            // Same rows as the reference's L2-normalised embeddings.
            let ours = rows_skip_header(&out);
            let reference = rows_skip_header(&data.join("reference/osnet_vtest/embeddings_l2.csv"));
            assert_eq!(ours.len(), n);
            for (a, b) in ours.iter().zip(&reference) {
                assert_eq!(a[..2], b[..2]);
                let dot: f64 = a[2..].iter().zip(&b[2..]).map(|(x, y)| x * y).sum();
                assert!(dot > 0.999, "cosine {dot}");
            }
        }
    }
}

fn rows_skip_header(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn bench_detect_writes_medians() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_dir(&data, "cli-bench-frames", 5);
    let json = common::temp_dir("cli-bench-out").join("bench.json");
    let o = kestrel()
        .args(["bench", "detect", "--arch", "yolox"])
        .arg("--model")
        .arg(data.join("models/yolox_nano.onnx"))
        .arg("--frames")
        .arg(&frames)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("p95"), "{stderr}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["frames"], 2); // 5 frames - 3 warm-up
    for k in ["preprocess_ms", "inference_ms", "postprocess_ms"] {
        assert!(j[k].as_f64().unwrap() > 0.0, "{k}: {j}");
    }
}

#[test]
fn errors_name_the_problem() {
    // No shared data needed: bad paths and flags fail with a clear message and a non-zero exit.
    let dir = common::temp_dir("cli-detect-errors");
    let o = kestrel()
        .args(["detect", "--arch", "yolox", "--model"])
        .arg(dir.join("missing.onnx"))
        .arg("--frames")
        .arg(&dir)
        .arg("--out")
        .arg(dir.join("d.txt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.onnx"));
    let o = kestrel()
        .args([
            "detect", "--arch", "ssd", "--model", "m.onnx", "--frames", ".", "--out", "x",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("fastestdet"));
    if !cfg!(feature = "ort") {
        let model = dir.join("m.onnx");
        std::fs::write(&model, b"not a model").unwrap();
        let o = kestrel()
            .args(["detect", "--arch", "yolox", "--backend", "ort", "--frames"])
            .arg(&dir)
            .arg("--model")
            .arg(&model)
            .arg("--out")
            .arg(dir.join("d.txt"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(String::from_utf8_lossy(&o.stderr).contains("built without the `ort` feature"));
    }
    // A class-names file that does not exist is an error even when no --classes filter uses it.
    let o = kestrel()
        .args(["detect", "--arch", "yolox", "--model", "m.onnx", "--names"])
        .arg(dir.join("no-names.txt"))
        .arg("--frames")
        .arg(&dir)
        .arg("--out")
        .arg(dir.join("d.txt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-names.txt"));
    // Option values that are not numbers in range fail at parsing, naming the option.
    for (flag, value, needle) in [
        ("--conf", "nan", "expected a finite number"),
        ("--nms", "1.5", "expected a number between 0 and 1"),
        ("--threads", "100000", "expected a thread count"),
    ] {
        let o = kestrel()
            .args([
                "detect", "--arch", "yolox", "--model", "m.onnx", flag, value,
            ])
            .arg("--frames")
            .arg(&dir)
            .arg("--out")
            .arg(dir.join("d.txt"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{flag} {value}");
        assert!(
            err.contains(flag) && err.contains(needle),
            "{flag} {value}: {err}"
        );
    }
    assert!(!dir.join("d.txt").exists());
}

/// `--backend auto` (the default) says which runtime it chose, on stderr and in the `bench detect` JSON: tract
/// with no onnxruntime anywhere in the environment; onnxruntime (in a build with the `ort` feature) when the
/// only trace of it is the wheel in the Python environment of `KESTREL_PYTHON` (where `--backend ort` finds it
/// too).
#[test]
fn backend_auto_names_the_backend_it_chose() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_dir(&data, "cli-auto-frames", 4);
    let dir = common::temp_dir("cli-auto-out");
    let model = data.join("models/yolox_nano.onnx");
    // An environment with no onnxruntime: no ORT_DYLIB_PATH, no interpreter to look beside.
    let run = |env: &[(&str, &Path)], backend: &str, out: &str| {
        let mut c = kestrel();
        c.env_remove("ORT_DYLIB_PATH")
            .env_remove("KESTREL_PYTHON")
            .env_remove("VIRTUAL_ENV")
            .env("PATH", dir.join("no-bin"));
        for (k, v) in env {
            c.env(k, v);
        }
        let json = dir.join(format!("{out}.json"));
        let o = c
            .args(["bench", "detect", "--arch", "yolox", "--warmup", "1"])
            .args(["--backend", backend, "--model"])
            .arg(&model)
            .arg("--frames")
            .arg(&frames)
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{stderr}");
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        (stderr, j)
    };
    let (stderr, j) = run(&[], "auto", "tract");
    let want = if cfg!(feature = "ort") {
        "yolox on auto: tract (ORT_DYLIB_PATH is unset and no Python interpreter"
    } else {
        "yolox on auto: tract (this build has no `ort` feature)"
    };
    assert!(stderr.contains(want), "{stderr}");
    assert_eq!(j["backend"], "tract", "{j}");
    assert_eq!(j["backend_requested"], "auto", "{j}");

    // The onnxruntime wheel's library, linked into a fake venv: found through KESTREL_PYTHON alone.
    let Some(lib) = std::env::var_os("ORT_DYLIB_PATH").filter(|_| cfg!(feature = "ort")) else {
        println!("skipping the onnxruntime half: no ORT_DYLIB_PATH or no `ort` feature");
        return;
    };
    let venv = dir.join("venv");
    let capi = venv.join("lib/python3.99/site-packages/onnxruntime/capi");
    std::fs::create_dir_all(&capi).unwrap();
    std::fs::create_dir_all(venv.join("bin")).unwrap();
    std::fs::write(venv.join("bin/python"), b"").unwrap();
    let linked = capi.join("libonnxruntime.so.1");
    std::os::unix::fs::symlink(&lib, &linked).unwrap();
    let python = venv.join("bin/python");
    let (stderr, j) = run(&[("KESTREL_PYTHON", &python)], "auto", "auto-ort");
    assert!(
        stderr.contains(&format!(
            "yolox on auto: ort (onnxruntime {} from the Python environment of {})",
            linked.display(),
            python.display()
        )),
        "{stderr}"
    );
    assert_eq!(j["backend"], "ort", "{j}");
    assert_eq!(j["backend_requested"], "auto", "{j}");
    // --backend ort finds the same library the same way.
    let (stderr, j) = run(&[("KESTREL_PYTHON", &python)], "ort", "ort");
    assert!(stderr.contains("yolox on ort,"), "{stderr}");
    assert_eq!(j["backend"], "ort", "{j}");
    assert_eq!(j["backend_requested"], "ort", "{j}");
}

//! `kestrel lookback` through the built binary: the sweep's JSON and plot, parameters by name, the ONNX
//! detector as a source, and errors for bad flags.

use crate::common;

use std::path::Path;
use std::process::{Command, Output};

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("running kestrel")
}

/// Runs kestrel, asserts it succeeded (its output in the message otherwise) and returns its stdout.
fn kestrel_ok(args: &[&str]) -> String {
    let run = kestrel(args);
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    stdout
}

fn text(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn runs(json: &Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["runs"].as_array().unwrap().clone()
}

fn field(runs: &[serde_json::Value], mode: &str, skip: u64, key: &str) -> f64 {
    runs.iter()
        .find(|r| r["mode"] == mode && r["skip"] == skip)
        .unwrap_or_else(|| panic!("no run {mode} skip {skip}"))[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{mode} skip {skip}: {key} is not a number"))
}

#[test]
fn blurcar2_sweep_writes_json_and_plot_with_the_library_figures() {
    let (Some(seq), Some(dets)) = (
        common::data("OTB/BlurCar2"),
        common::data("reference/yolox_blurcar2/dets.txt"),
    ) else {
        return;
    };
    let out = common::temp_dir("lookback-cli-blurcar2");
    let (json, png) = (out.join("sweep.json"), out.join("sweep.png"));
    let stdout = kestrel_ok(&[
        "lookback",
        "--quiet",
        "--frames",
        text(&seq.join("img")),
        "--dets",
        text(&dets),
        "--gt",
        text(&seq.join("groundtruth_rect.txt")),
        "--modes",
        "lookback,motion-off",
        "--skips",
        "0,4",
        "--json",
        text(&json),
        "--plot",
        text(&png),
    ]);
    // The table has one row per mode and skip; the JSON the fields.
    assert_eq!(
        stdout
            .lines()
            .filter(|l| l.starts_with("lookback ") || l.starts_with("motion-off "))
            .count(),
        4
    );
    let r = runs(&json);
    assert_eq!(r.len(), 4);
    for row in &r {
        for key in [
            "mode",
            "skip",
            "clock",
            "latency_ms_mean",
            "latency_ms_p99",
            "latency_ms_max",
            "iou_tp",
            "ncd_tp",
            "fps",
            "hota",
            "idf1",
        ] {
            assert!(row.get(key).is_some(), "missing {key}");
        }
        assert_eq!(row["clock"], "virtual");
        assert!(
            row["hota"].is_null(),
            "single-target ground truth has no HOTA"
        );
    }
    // The figures of the library sweep (tests/lookback_blurcar2.rs): 99.0 % and 92.5 % (198 and 185 of
    // 200 frames), within one frame.
    for (skip, want) in [(0, 0.99), (4, 0.925)] {
        let got = field(&r, "lookback", skip, "iou_tp");
        assert!((got - want).abs() <= 0.005 + 1e-12, "skip {skip}: {got}");
    }
    assert!(field(&r, "motion-off", 4, "iou_tp") < 0.5);
    let img = image::open(&png).unwrap();
    assert!(img.width() >= 400 && img.height() >= 300);
}

#[test]
fn parameters_by_name() {
    let run = kestrel(&["lookback", "--list-params"]);
    assert!(run.status.success());
    let listed = String::from_utf8_lossy(&run.stdout);
    for (k, _, _) in kestrel::lookback::LOOKBACK_KEYS {
        assert!(listed.contains(k), "--list-params lacks {k}");
    }

    // A parameter changes the run: with keep-alive 0 every track ends on its first missed frame.
    let (Some(seq), Some(dets)) = (
        common::data("OTB/BlurCar2"),
        common::data("reference/yolox_blurcar2/dets.txt"),
    ) else {
        return;
    };
    let out = common::temp_dir("lookback-cli-set");
    let json = out.join("s.json");
    let (img, gt) = (seq.join("img"), seq.join("groundtruth_rect.txt"));
    let base = [
        "lookback",
        "--quiet",
        "--frames",
        text(&img),
        "--dets",
        text(&dets),
        "--gt",
        text(&gt),
        "--modes",
        "lookback",
        "--skips",
        "4",
        "--json",
        text(&json),
    ];
    let mut args = base.to_vec();
    args.extend(["--set", "keep_alive=0"]);
    assert!(kestrel(&args).status.success());
    let short = field(&runs(&json), "lookback", 4, "iou_tp");
    assert!(kestrel(&base).status.success());
    let default = field(&runs(&json), "lookback", 4, "iou_tp");
    assert!(short < default, "keep_alive=0: {short} vs {default}");
}

#[test]
fn bad_flags_are_errors() {
    let frames = common::data("OTB/BlurCar2/img");
    let dir = frames.as_deref().unwrap_or(Path::new("."));
    let cases: [(&[&str], &str); 4] = [
        (
            &["--set", "plus.nope=1"],
            "unknown look-back parameter `plus.nope`",
        ),
        (&["--set", "lk.win_size=4"], "must be an odd number"),
        (&["--set", "keep_alive"], "--set expects key=value"),
        (
            &["--dets", "a.txt", "--model", "b.onnx", "--arch", "yolox"],
            "give only one of --dets, --model and --sim-from-gt",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec!["lookback", "--quiet", "--frames", text(dir)];
        args.extend_from_slice(extra);
        let run = kestrel(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{extra:?} succeeded");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
    }
    let run = kestrel(&["lookback", "--quiet", "--frames", text(dir)]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("give a detector"));
}

/// Three textured 64x48 frames (a pattern shifted by one pixel per frame) in a new folder.
fn tiny_frames(name: &str) -> std::path::PathBuf {
    let dir = common::temp_dir(name);
    for k in 0..3u32 {
        let img = image::RgbImage::from_fn(64, 48, |x, y| {
            let v = (((x + k) * 37 + y * 91) % 251) as u8;
            image::Rgb([v, v, v])
        });
        img.save(dir.join(format!("{:06}.png", k + 1))).unwrap();
    }
    dir
}

#[test]
fn numbers_that_would_misbehave_and_unusable_outputs_fail_before_the_sweep() {
    let frames = tiny_frames("lookback-cli-guards");
    let dets = frames.join("det.txt");
    // Frames 1-3 plus one detection at frame 9, past the three frames.
    std::fs::write(
        &dets,
        "1,-1,10,10,20,20,0.9\n2,-1,11,10,20,20,0.9\n3,-1,12,10,20,20,0.9\n9,-1,12,10,20,20,0.9\n",
    )
    .unwrap();
    let base = [
        "lookback",
        "--quiet",
        "--frames",
        text(&frames),
        "--dets",
        text(&dets),
    ];
    let cases: [(&[&str], &str); 6] = [
        // A range this long used to be expanded (16 GB) before anything was checked.
        (
            &["--skips", "0-4000000000"],
            "a skip is at most 1000, found 4000000000",
        ),
        (&["--max-frames", "0"], "expected a whole number >= 1"),
        (&["--sim-noise", "nan"], "expected a finite number"),
        (
            &["--set", "key_frames.max_skip=4000000000"],
            "must be at most 1000",
        ),
        // A detector time this long overflowed the detector thread's sleep (a panic).
        (
            &["--det-ms", "1e30", "--clock", "real"],
            "a detector time of 0 to 3600000 ms",
        ),
        (
            &["--set", "plus.size_smoothing=5"],
            "must be between 0 and 1",
        ),
    ];
    for (extra, message) in cases {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let run = kestrel(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{extra:?} succeeded");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{extra:?}: {stderr}");
    }

    // The plot's folder is missing: refused before the sweep, and the JSON is not written either.
    let json = frames.join("out.json");
    let mut args = base.to_vec();
    let plot = frames.join("missing/plot.png");
    args.extend_from_slice(&["--skips", "0", "--json", text(&json), "--plot", text(&plot)]);
    let run = kestrel(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("missing does not exist"), "{stderr}");
    assert!(!json.exists());

    // A detection past the last frame is reported, not left out unsaid.
    let mut args = base.to_vec();
    args.extend_from_slice(&["--skips", "0", "--modes", "lookback", "--json", text(&json)]);
    let run = kestrel(&args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("1 detection(s) in frames 9..=9 lie past the last of the 3 frames"),
        "{stderr}"
    );

    let run = kestrel(&[
        "bench",
        "lookback",
        "--frames",
        text(&frames),
        "--dets",
        text(&dets),
        "--skip",
        "4000000000",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("4000000000 is not in 0..=1000"), "{stderr}");
}

#[test]
fn onnx_detector_as_the_source() {
    let (Some(seq), Some(model)) = (
        common::data("OTB/BlurCar2"),
        common::data("models/yolox_nano.onnx"),
    ) else {
        return;
    };
    let out = common::temp_dir("lookback-cli-model");
    let json = out.join("m.json");
    kestrel_ok(&[
        "lookback",
        "--quiet",
        "--frames",
        text(&seq.join("img")),
        "--max-frames",
        "20",
        "--model",
        text(&model),
        "--arch",
        "yolox",
        "--classes",
        "car",
        "--gt",
        text(&seq.join("groundtruth_rect.txt")),
        "--modes",
        "lookback,every-frame",
        "--skips",
        "0",
        "--json",
        text(&json),
    ]);
    // yolox_nano finds the car in 199 of the first 200 frames (reference/yolox_blurcar2/README.md); the
    // every-frame run sees every frame's answer, so all 20 frames here are hits.
    assert_eq!(field(&runs(&json), "every-frame", 0, "iou_tp"), 1.0);
    assert!(field(&runs(&json), "lookback", 0, "iou_tp") >= 0.9);
}

#[test]
fn bench_lookback_times_every_mode_beside_every_frame() {
    let (Some(seq), Some(dets)) = (
        common::data("OTB/BlurCar2/img"),
        common::data("reference/yolox_blurcar2/dets.txt"),
    ) else {
        return;
    };
    let out = common::temp_dir("lookback-cli-bench");
    let json = out.join("bench.json");
    // A short run: 12 frames paced at 100 fps, inference padded to 20 ms, two rounds.
    let o = kestrel(&[
        "bench",
        "lookback",
        "--frames",
        text(&seq),
        "--dets",
        text(&dets),
        "--max-frames",
        "12",
        "--fps",
        "100",
        "--det-ms",
        "20",
        "--skip",
        "2",
        "--repeat",
        "2",
        "--json",
        text(&json),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("12 frames paced at 100 fps, skip 2, detector padded to 20 ms"));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        (doc["frames"].as_u64(), doc["rounds"].as_u64()),
        (Some(12), Some(2))
    );
    let runs = doc["runs"].as_array().unwrap();
    let modes: Vec<&str> = runs.iter().map(|r| r["mode"].as_str().unwrap()).collect();
    assert_eq!(modes, ["every-frame", "lookback", "lookback-plus"]);
    // every-frame waits for one padded inference on every frame, so its mean is at least 20 ms, and
    // every ratio is taken against it.
    let every = &runs[0];
    assert!(
        every["latency_ms_mean"].as_f64().unwrap() >= 20.0,
        "{every}"
    );
    assert_eq!(every["mean_vs_every_frame"].as_f64(), Some(1.0));
    for r in runs {
        let (mean, p99) = (
            r["latency_ms_mean"].as_f64().unwrap(),
            r["latency_ms_p99"].as_f64().unwrap(),
        );
        assert!(mean > 0.0 && p99 >= mean, "{r}");
        let ratio = r["mean_vs_every_frame"].as_f64().unwrap();
        assert!((ratio - mean / every["latency_ms_mean"].as_f64().unwrap()).abs() < 1e-12);
    }
    // A detector is required, and at least one round.
    let o = kestrel(&["bench", "lookback", "--frames", text(&seq)]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("give a detector"));
    let o = kestrel(&[
        "bench",
        "lookback",
        "--frames",
        text(&seq),
        "--dets",
        text(&dets),
        "--repeat",
        "0",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--repeat") && err.contains("expected a whole number >= 1"),
        "{err}"
    );
}

#[test]
fn lookback_density_and_streams_benches_report_the_library_loop() {
    use kestrel::bench::lookback_scene;
    use kestrel::lookback::{LookbackParams, Mode};
    use kestrel::streams::LookbackStream;
    let out = common::temp_dir("lookback-cli-density");
    let json = out.join("d.json");
    kestrel_ok(&[
        "bench",
        "lookback-density",
        "--mode",
        "lookback",
        "--objects",
        "1,4",
        "--skip",
        "1",
        "--frames",
        "20",
        "--passes",
        "1",
        "--size",
        "160x120",
        "--json",
        text(&json),
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, n) in rows.iter().zip([1usize, 4]) {
        assert_eq!(row["objects"], n);
        // The tracks it counted are those of the library's loop on the same scene.
        let scene = lookback_scene(n, 20, (160, 120), 1).unwrap();
        let mut s =
            LookbackStream::new(Mode::Lookback, LookbackParams::default(), 30.0, 1).unwrap();
        let mut tracks = 0;
        for f in &scene.frames {
            s.step(f, |j| &scene.detections[j]).unwrap();
            tracks += s.output().len();
        }
        assert!(tracks > 0);
        assert_eq!(
            row["tracks_per_frame"].as_f64().unwrap(),
            tracks as f64 / 20.0
        );
        assert!(row["us_per_frame"].as_f64().unwrap() > 0.0);
        // Over 20 frames the nearest-rank p99 is the slowest frame, at least the mean.
        assert!(row["p99_us_per_frame"].as_f64().unwrap() >= row["us_per_frame"].as_f64().unwrap());
    }

    let json = out.join("s.json");
    let stdout = kestrel_ok(&[
        "bench",
        "streams",
        "--tracker",
        "lookback-plus",
        "--objects",
        "3",
        "--streams",
        "1,2",
        "--frames",
        "12",
        "--size",
        "160x120",
        "--json",
        text(&json),
    ]);
    assert!(
        stdout.contains("lookback-plus frame loop on 160x120 scenes, skip 4, 3 objects/frame"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        (v["skip"].as_u64(), v["size"].as_str()),
        (Some(4), Some("160x120"))
    );
    let runs = v["runs"].as_array().unwrap();
    let counts: Vec<_> = runs
        .iter()
        .map(|r| r["streams"].as_u64().unwrap())
        .collect();
    assert_eq!(counts, [1, 2]);
    for r in runs {
        let q = |k: &str| r[k].as_f64().unwrap();
        assert!(
            q("p50_ms") <= q("p99_ms") && q("p99_ms") <= q("max_ms"),
            "{r}"
        );
    }

    let run = kestrel(&["bench", "streams", "--tracker", "deepsort"]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("unknown tracker \"deepsort\""), "{stderr}");
    let run = kestrel(&[
        "bench",
        "lookback-density",
        "--mode",
        "interp-delayed",
        "--objects",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("interp-delayed outputs frames late"),
        "{stderr}"
    );
}

//! `kestrel track` end to end: the binary on the shared data reproduces the reference tracker files,
//! parameters through --set / --config / --list-params, timing JSON, and bad input failing cleanly.
use crate::common;

use std::path::Path;
use std::process::{Command, Output};

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

fn sorted_lines(path: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(str::to_owned)
        .collect();
    v.sort();
    v
}

/// `kestrel track --tracker sort --dets DETS --out OUT` plus `extra`.
fn sort_on(dets: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "track",
        "--tracker",
        "sort",
        "--dets",
        s(dets),
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    kestrel(&args)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// ByteTrack's MOT17 ablation through the CLI: the seqinfo frame rates (14 fps for MOT17-05, 25 for
/// MOT17-13) turn track_buffer 30 into the reference's per-sequence buffers, and the files equal the
/// reference files line for line (up to line order).
#[test]
fn bytetrack_split_equals_reference_files() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let out = common::temp_dir("cli_track_bytetrack");
    let cfg = out.join("ablation.toml");
    std::fs::write(
        &cfg,
        "[bytetrack]\ntrack_thresh = 0.6\nmatch_thresh = 0.9\n",
    )
    .unwrap();
    let res = out.join("results");
    let timing = out.join("timing.json");
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--mot-dir",
        s(&data.join("MOT17/val_half")),
        "--out-dir",
        s(&res),
        "--config",
        s(&cfg),
        "--set",
        "min_box_area=100",
        "--timing-json",
        s(&timing),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("2652 frames") && stdout.contains("45830 rows"),
        "{stdout}"
    );
    for seq in ["02", "04", "05", "09", "10", "11", "13"] {
        let name = format!("MOT17-{seq}-FRCNN.txt");
        let reference = data
            .join("reference/trackers/MOT17-val_half/bytetrack_original")
            .join(&name);
        assert_eq!(
            sorted_lines(&res.join(&name)),
            sorted_lines(&reference),
            "{name}"
        );
    }
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&timing).unwrap()).unwrap();
    assert_eq!(t["frames"], 2652);
    assert!(t["assoc_seconds"].as_f64().unwrap() > 0.0);
    assert!(t["fps"].as_f64().unwrap() > 0.0);
}

/// SORT on one file with its seqinfo.ini: the reference rows without the id column (the original's ids
/// continue across sequences).
#[test]
fn sort_file_equals_reference_rows() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let out = common::temp_dir("cli_track_sort");
    let res = out.join("Venice-2.txt");
    let seq = data.join("MOT15/train/Venice-2");
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--dets",
        s(&seq.join("det/sort_frcnn_det.txt")),
        "--seqinfo",
        s(&seq.join("seqinfo.ini")),
        "--out",
        s(&res),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let strip_id = |lines: Vec<String>| -> Vec<String> {
        let mut v: Vec<String> = lines
            .iter()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                format!("{},{}", f[0], f[2..].join(","))
            })
            .collect();
        v.sort();
        v
    };
    let reference = data.join("reference/trackers/MOT15-train/sort_original/Venice-2.txt");
    assert_eq!(
        strip_id(sorted_lines(&res)),
        strip_id(sorted_lines(&reference))
    );
}

#[test]
fn list_params_shows_every_parameter_with_its_default() {
    let o = kestrel(&["track", "--tracker", "bytetrack", "--list-params"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for (name, default) in [
        ("track_thresh", "0.5"),
        ("match_thresh", "0.8"),
        ("track_buffer", "30"),
        ("frame_rate", "30.0"),
        ("min_box_area", "10.0"),
        ("aspect_ratio_thresh", "1.6"),
        ("mot20", "false"),
    ] {
        assert!(
            text.lines()
                .any(|l| l.contains(name) && l.contains(&format!("default {default}"))),
            "{name} {default}\n{text}"
        );
    }
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--list-params",
        "--set",
        "min_hits=5",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("max_age") && text.contains("(set: 5)"),
        "{text}"
    );
}

#[test]
fn bad_parameters_and_input_fail_cleanly() {
    let dir = common::temp_dir("cli_track_errors");
    let dets = dir.join("det.txt");
    std::fs::write(&dets, "1,-1,10,10,20,40,0.9\n2,-1,11,10,20,40,0.9\n").unwrap();
    let out = dir.join("out.txt");

    // Unknown --set key.
    let o = sort_on(&dets, &out, &["--set", "max_ag=2"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown parameter `max_ag`"));
    assert!(!out.exists());

    // Unknown key in a config file: named with the file.
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "track_thresh = 0.6\ntrack_tresh = 0.7\n").unwrap();
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--dets",
        s(&dets),
        "--out",
        s(&out),
        "--config",
        s(&cfg),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("`track_tresh`"),
        "{err}"
    );

    // A malformed detection row: file and line named, no output file.
    let broken = dir.join("broken.txt");
    std::fs::write(&broken, "1,-1,10,10,20,40,0.9\n2,-1,11,10,-20,40,0.9\n").unwrap();
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--dets",
        s(&broken),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("broken.txt:2") && err.contains("bb_width"),
        "{err}"
    );
    assert!(!out.exists());

    // ... dropped with a counted warning under --skip-invalid.
    let o = sort_on(&broken, &out, &["--skip-invalid"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("skipped 1 invalid detection"));
    // SORT reports the track in frame 1 (within the first min_hits frames); frame 2 had no detection.
    assert_eq!(
        sorted_lines(&out),
        vec!["1,1,10.00,10.00,20.00,40.00,1,-1,-1,-1".to_string()]
    );

    // Neither source given.
    let o = kestrel(&["track", "--tracker", "sort"]);
    assert!(!o.status.success());

    // A filter value that would silently drop every row (NaN compares false) is refused by name.
    let o = sort_on(&dets, &out, &["--min-box-area", "nan"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--min-box-area") && err.contains("expected a finite number"),
        "{err}"
    );

    // Every output path is checked before the work: a missing folder for --timing-json leaves no
    // tracks file behind either.
    let _ = std::fs::remove_file(&out);
    let o = sort_on(
        &dets,
        &out,
        &["--timing-json", s(&dir.join("no-such-dir/t.json"))],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no-such-dir does not exist"), "{err}");
    assert!(!out.exists());

    // Detections past the sequence's seqLength would become results the evaluation rejects: named here.
    let info = dir.join("seqinfo.ini");
    std::fs::write(
        &info,
        "[Sequence]\nname=S\nimDir=img1\nframeRate=30\nseqLength=1\nimWidth=640\nimHeight=480\nimExt=.jpg\n",
    )
    .unwrap();
    let o = sort_on(&dets, &out, &["--seqinfo", s(&info)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("detections up to frame 2, past seqLength=1 of")
            && err.contains("seqinfo.ini"),
        "{err}"
    );
    assert!(!out.exists());

    // A start frame past the last one would track nothing and write an empty file.
    let o = sort_on(&dets, &out, &["--start-frame", "9"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--start-frame 9 is past the last frame"),
        "{err}"
    );
    assert!(!out.exists());

    // Decimals past f64's 17 significant digits used to panic in the formatter at 65536.
    let o = sort_on(&dets, &out, &["--decimals", "65536"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("0..=17"));
    assert!(!out.exists());

    // An output folder with a file in its place is named as such.
    let o = kestrel(&["demo", "--small", "--no-video", "--out", s(&dets)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("det.txt: exists and is not a folder"), "{err}");

    // A look-back run over an empty frame folder is an error, not an empty result.
    let empty = dir.join("empty-frames");
    std::fs::create_dir_all(&empty).unwrap();
    let o = kestrel(&[
        "track",
        "--tracker",
        "lookback",
        "--frames",
        s(&empty),
        "--dets",
        s(&dets),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no frames (.jpg/.jpeg/.png/.bmp) found"));
    assert!(!out.exists());
}

/// OC-SORT through the CLI on MOT17 val-half with the original driver's settings (det_thresh 0.6 and
/// the other defaults, output filter w*h > 100 and not w/h > 1.6, `%.2f`, conf 1): every sequence's
/// file equals the original OC-SORT's (`reference/trackers/MOT17-val_half/ocsort_original`), ids
/// included, up to line order.
#[test]
fn ocsort_split_equals_reference_files() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let out = common::temp_dir("cli_track_ocsort");
    let res = out.join("results");
    let o = kestrel(&[
        "track",
        "--tracker",
        "ocsort",
        "--mot-dir",
        s(&data.join("MOT17/val_half")),
        "--out-dir",
        s(&res),
        "--set",
        "det_thresh=0.6",
        "--min-box-area",
        "100",
        "--max-aspect-ratio",
        "1.6",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("ocsort: 7 sequence(s)"), "{stdout}");
    for seq in ["02", "04", "05", "09", "10", "11", "13"] {
        let name = format!("MOT17-{seq}-FRCNN.txt");
        let reference = data
            .join("reference/trackers/MOT17-val_half/ocsort_original")
            .join(&name);
        assert_eq!(
            sorted_lines(&res.join(&name)),
            sorted_lines(&reference),
            "{name}"
        );
    }
}

#[test]
fn ocsort_list_params_shows_its_defaults() {
    let o = kestrel(&["track", "--tracker", "ocsort", "--list-params"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for (name, default) in [
        ("det_thresh", "0.6"),
        ("max_age", "30"),
        ("min_hits", "3"),
        ("iou_threshold", "0.3"),
        ("delta_t", "3"),
        ("inertia", "0.2"),
        ("use_byte", "false"),
    ] {
        assert!(
            text.lines()
                .any(|l| l.contains(name) && l.contains(&format!("default {default}"))),
            "{name} {default}\n{text}"
        );
    }
}

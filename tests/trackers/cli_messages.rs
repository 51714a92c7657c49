//! The warnings and refusals of issue 21 where a silent result would mislead, and the command-line rules
//! every command shares (`--out` / `--out-dir` parents, no empty output folder after a failure, frame
//! flags without frames, `--out` optional beside `--jsonl` / `--render`), each with its exact text.
use crate::common;

use std::path::Path;
use std::process::{Command, Output};

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The run failed (exit 1 or clap's 2) with `text` on stderr; returns stderr.
fn fails_with(o: &Output, text: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        !o.status.success(),
        "expected a failure, got success; stderr:\n{err}"
    );
    assert!(err.contains(text), "expected {text:?} in stderr:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// A MOTChallenge-like benchmark folder `B/{train,val_half}/SEQ/seqinfo.ini` under `root`.
fn benchmark_tree(root: &Path) -> std::path::PathBuf {
    let bench = root.join("MOT17");
    for split in ["train", "val_half"] {
        let seq = bench.join(split).join("SEQ-01");
        std::fs::create_dir_all(seq.join("det")).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            "[Sequence]\nname=SEQ-01\nimDir=img1\nframeRate=30\nseqLength=3\nimWidth=100\nimHeight=100\nimExt=.jpg\n",
        )
        .unwrap();
        std::fs::write(seq.join("det/det.txt"), "1,-1,10,10,20,20,0.9\n").unwrap();
    }
    bench
}

/// The first `n` frames of `frames` linked into a fresh folder `name`.
fn first_frames(frames: &Path, n: usize, name: &str) -> std::path::PathBuf {
    let dir = common::temp_dir(name);
    let mut files: Vec<_> = std::fs::read_dir(frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for f in files.iter().take(n) {
        std::os::unix::fs::symlink(f, dir.join(f.file_name().unwrap())).unwrap();
    }
    dir
}

#[test]
fn mot_dir_one_level_off_says_where_to_point() {
    let tmp = common::temp_dir("msg_mot_dir");
    let bench = benchmark_tree(&tmp);
    let out = tmp.join("res");
    let run = |dir: &Path| {
        kestrel(&[
            "track",
            "--tracker",
            "sort",
            "--mot-dir",
            s(dir),
            "--out-dir",
            s(&out),
        ])
    };
    let err = fails_with(&run(&bench), "is a benchmark folder, not a split");
    assert!(
        err.contains(&format!(
            "point at a split such as {} (its splits: train, val_half)",
            bench.join("val_half").display()
        )),
        "{err}"
    );
    let seq = bench.join("train/SEQ-01");
    let err = fails_with(
        &run(&seq),
        "is a sequence folder (it holds seqinfo.ini), not a split",
    );
    assert!(
        err.contains(&format!(
            "use its parent ({})",
            bench.join("train").display()
        )),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "or track this sequence alone with --dets {}/det/det.txt --seqinfo {}/seqinfo.ini",
            seq.display(),
            seq.display()
        )),
        "{err}"
    );
    assert!(!out.exists(), "a refused run must not create --out-dir");
    // The split itself is accepted.
    let o = run(&bench.join("train"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("SEQ-01.txt").is_file());
}

#[test]
fn eval_gt_one_level_off_says_where_to_point() {
    let tmp = common::temp_dir("msg_eval_gt");
    let bench = benchmark_tree(&tmp);
    let res = tmp.join("res");
    std::fs::create_dir_all(&res).unwrap();
    let run = |gt: &Path| {
        kestrel(&[
            "eval",
            "--benchmark",
            "MOT17",
            "--gt",
            s(gt),
            "--results",
            s(&res),
        ])
    };
    fails_with(&run(&bench), "--gt: ");
    fails_with(
        &run(&bench),
        "is a benchmark folder, not a split: point at a split such as",
    );
    let err = fails_with(&run(&bench.join("val_half/SEQ-01")), "is a sequence folder");
    assert!(
        err.contains("with --seqs SEQ-01 to score this sequence alone"),
        "{err}"
    );
}

#[test]
fn frames_given_a_video_file_points_to_video() {
    let tmp = common::temp_dir("msg_frames_file");
    let mp4 = tmp.join("clip.mp4");
    std::fs::write(&mp4, b"not really a video").unwrap();
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--frames",
        s(&mp4),
        "--model",
        "m.onnx",
        "--arch",
        "yolox",
        "--out",
        s(&tmp.join("t.txt")),
    ]);
    fails_with(
        &o,
        &format!(
            "{} is a file; --frames takes a folder of images: for a video use --video {}",
            mp4.display(),
            mp4.display()
        ),
    );
    // A command without --video says how to make a folder instead.
    let o = kestrel(&[
        "flow",
        "--frames",
        s(&mp4),
        "--corners",
        "5",
        "--out",
        "x.csv",
    ]);
    fails_with(&o, "decode a video into one first (ffmpeg -i");
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--video",
        s(&tmp),
        "--out",
        "t.txt",
    ]);
    fails_with(
        &o,
        "is a folder; --video takes a video file (a folder of images goes to --frames)",
    );
}

/// The video is checked when the command line is read, before the model (which takes seconds) loads:
/// the model named here does not exist either, and only the video is reported.
#[test]
fn missing_video_is_reported_before_the_model_loads() {
    let tmp = common::temp_dir("msg_missing_video");
    let video = tmp.join("nope.mp4");
    for cmd in [
        vec!["track", "--tracker", "bytetrack", "--out", "t.txt"],
        vec!["detect", "--out", "d.txt"],
    ] {
        let mut args = cmd.clone();
        args.extend([
            "--video",
            s(&video),
            "--model",
            "missing.onnx",
            "--arch",
            "yolox",
        ]);
        let err = fails_with(
            &kestrel(&args),
            &format!("{}: no such video file", video.display()),
        );
        assert!(!err.contains("missing.onnx"), "{err}");
    }
}

#[test]
fn a_reid_model_given_as_a_detector_points_to_embed() {
    let Some(osnet) = common::data("models/osnet_x0_25_msmt17.onnx") else {
        return;
    };
    let Some(frames) = common::data("video/vtest_frames") else {
        return;
    };
    let tmp = common::temp_dir("msg_reid_as_detector");
    let frames = first_frames(&frames, 1, "msg_reid_frames");
    let o = kestrel(&[
        "detect",
        "--model",
        s(&osnet),
        "--arch",
        "yolox",
        "--frames",
        s(&frames),
        "--out",
        s(&tmp.join("d.txt")),
    ]);
    let err = fails_with(
        &o,
        "the model takes 128x256 inputs (portrait crops of one person): it looks like a \
         re-identification model, not a detector. Compute its embeddings with `kestrel embed --model",
    );
    assert!(err.contains(s(&osnet)), "{err}");
    assert!(!tmp.join("d.txt").exists());
}

/// A YOLOX model decoded as YOLOv5 finds nothing; so does any model above its scores. The run still
/// writes its (empty) output, and says why it may be empty, naming --arch and --conf.
#[test]
fn no_box_on_the_first_frames_names_arch_and_conf() {
    let Some(model) = common::data("models/yolox_nano.onnx") else {
        return;
    };
    let Some(frames) = common::data("video/vtest_frames") else {
        return;
    };
    let tmp = common::temp_dir("msg_no_box");
    let frames = first_frames(&frames, 3, "msg_no_box_frames");
    let out = tmp.join("d.txt");
    let o = kestrel(&[
        "detect",
        "--model",
        s(&model),
        "--arch",
        "yolox",
        "--conf",
        "0.999",
        "--frames",
        s(&frames),
        "--out",
        s(&out),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "warning: {}: no box above --conf 0.999 in the first 3 frames. If the frames show objects, \
             check that --arch yolox is the model's family (yolox, yolov5, yolov8, fastestdet: another \
             family's output decodes to nothing), then try a lower --conf",
            model.display()
        )),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "");
    // The default threshold finds people: no warning.
    let o = kestrel(&[
        "detect",
        "--model",
        s(&model),
        "--arch",
        "yolox",
        "--frames",
        s(&frames),
        "--out",
        s(&out),
    ]);
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("no box above"));
}

/// val_half results scored against the whole train sequence: the first half has ground truth and no
/// result row, which lowers every score without a word unless the run warns.
#[test]
fn eval_warns_when_results_miss_a_stretch_of_ground_truth() {
    let Some(train) = common::data("MOT17/train") else {
        return;
    };
    let Some(res) = common::data("reference/trackers/MOT17-val_half/bytetrack_original") else {
        return;
    };
    let Some(val_half) = common::data("MOT17/val_half") else {
        return;
    };
    let o = kestrel(&[
        "eval",
        "--benchmark",
        "MOT17",
        "--gt",
        s(&train),
        "--results",
        s(&res),
        "--seqs",
        "MOT17-05-FRCNN",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the results have no row through long stretches"),
        "{err}"
    );
    assert!(err.contains("\n  MOT17-05-FRCNN: frames 1-"), "{err}");
    assert!(err.contains("--gt MOT17/val_half"), "{err}");
    // Against their own split, no warning.
    let o = kestrel(&[
        "eval",
        "--benchmark",
        "MOT17",
        "--gt",
        s(&val_half),
        "--results",
        s(&res),
        "--seqs",
        "MOT17-05-FRCNN",
    ]);
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("no row through"));
}

#[test]
fn out_and_out_dir_refuse_a_missing_parent_alike() {
    let tmp = common::temp_dir("msg_parents");
    let bench = benchmark_tree(&tmp);
    let dets = bench.join("train/SEQ-01/det/det.txt");
    let missing = tmp.join("no/such");
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--dets",
        s(&dets),
        "--out",
        s(&missing.join("t.txt")),
    ]);
    fails_with(
        &o,
        &format!("the output directory {} does not exist", missing.display()),
    );
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--mot-dir",
        s(&bench.join("train")),
        "--out-dir",
        s(&missing.join("res")),
    ]);
    fails_with(
        &o,
        &format!("the output directory {} does not exist", missing.display()),
    );
    assert!(!tmp.join("no").exists());
}

#[test]
fn a_failed_run_leaves_no_empty_output_folder() {
    let tmp = common::temp_dir("msg_empty_dir");
    let bench = benchmark_tree(&tmp);
    std::fs::write(bench.join("train/SEQ-01/det/det.txt"), "1,-1,10,10,20\n").unwrap();
    let out = tmp.join("res");
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--mot-dir",
        s(&bench.join("train")),
        "--out-dir",
        s(&out),
    ]);
    fails_with(&o, "det.txt:1");
    assert!(!out.exists(), "the failed run left {}", out.display());
    // refine lists its inputs, creates the folder, then reads them: a bad file fails after the folder.
    let input = tmp.join("in");
    std::fs::create_dir_all(&input).unwrap();
    std::fs::write(input.join("S.txt"), "1,1,x\n").unwrap();
    let o = kestrel(&[
        "refine",
        "--in",
        s(&input),
        "--out",
        s(&out),
        "--interpolate",
        "5",
    ]);
    fails_with(&o, "S.txt");
    assert!(!out.exists(), "the failed refine left {}", out.display());
    // A folder that was there before stays.
    std::fs::create_dir_all(&out).unwrap();
    let o = kestrel(&[
        "refine",
        "--in",
        s(&input),
        "--out",
        s(&out),
        "--interpolate",
        "5",
    ]);
    assert!(!o.status.success());
    assert!(out.is_dir());
}

#[test]
fn frame_flags_without_frames_are_refused() {
    let tmp = common::temp_dir("msg_frame_flags");
    let bench = benchmark_tree(&tmp);
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--mot-dir",
        s(&bench.join("train")),
        "--out-dir",
        s(&tmp.join("res")),
        "--max-frames",
        "2",
    ]);
    fails_with(
        &o,
        "--max-frames applies to --video and --frames only; with --dets, --mot-dir or --kitti-dets",
    );
    assert!(!tmp.join("res").exists());
}

#[test]
fn video_runs_need_some_output() {
    let tmp = common::temp_dir("msg_video_out");
    let o = kestrel(&[
        "track",
        "--tracker",
        "bytetrack",
        "--frames",
        s(&tmp),
        "--model",
        "m.onnx",
        "--arch",
        "yolox",
    ]);
    fails_with(
        &o,
        "--video/--frames need an output: --out FILE (the tracks), --jsonl FILE|- or --render FILE",
    );
}

#[test]
fn model_help_is_written_for_its_command() {
    let help = |cmd: &str| {
        let o = kestrel(&[cmd, "--help"]);
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    };
    let track = help("track");
    assert!(!track.contains("bench detect"), "{track}");
    assert!(track.contains("unless --dets gives the boxes"), "{track}");
    assert!(help("detect").contains("decoded as --arch says (required)"));
    assert!(help("lookback").contains("one of --dets, --model and --sim-from-gt"));
}

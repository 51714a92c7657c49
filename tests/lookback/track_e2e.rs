//! `kestrel track --frames DIR | --video FILE --model ... --arch yolox`: decode -> detect -> track on the
//! first frames of vtest (YOLOX-Nano, persons), with the tracks file, `--jsonl` and `--render` checked.
//!
//! Known answer: OC-SORT reports a matched track's detection box itself, so tracking the live detector's
//! boxes must give the same tracks as tracking onnxruntime's reference detections of the same frames
//! (`reference/yolox_vtest/vtest_dets.txt`, through `--dets`), up to the detectors' tiny differences.
use crate::common;

use kestrel::BBox;
use kestrel::io::jsonl::{FrameRecord, parse_jsonl, read_jsonl};
use kestrel::io::mot::{MotRow, read_rows};
use std::collections::HashSet;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Instant;

/// Frames used (of 100): enough for tracks to be confirmed and to move, small for test time.
const N: u32 = 16;

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

struct Data {
    frames: PathBuf,
    model: PathBuf,
    dets: PathBuf,
}

fn data() -> Option<Data> {
    Some(Data {
        frames: common::data("video/vtest_frames")?,
        model: common::data("models/yolox_nano.onnx")?,
        dets: common::data("reference/yolox_vtest/vtest_dets.txt")?,
    })
}

fn track_frames(d: &Data, tracker: &str, out: &Path, extra: &[&str]) -> Output {
    let n = N.to_string();
    let mut args = vec![
        "track",
        "--frames",
        s(&d.frames),
        "--max-frames",
        &n,
        "--model",
        s(&d.model),
        "--arch",
        "yolox",
        "--classes",
        "person",
        "--tracker",
        tracker,
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    let o = kestrel(&args);
    assert!(
        o.status.success(),
        "{tracker}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// [`data`] and the shared video, when ffmpeg is there to decode it (skipped with the reason otherwise).
fn video_data() -> Option<(Data, PathBuf)> {
    let d = data()?;
    let video = common::data("video/vtest_h264.mp4")?;
    if !kestrel::viz::video::ffmpeg_available(Path::new("ffmpeg")) {
        common::skip("ffmpeg is not installed (apt-get install ffmpeg)");
        return None;
    }
    Some((d, video))
}

/// A valid MOTChallenge result file: frames in 1..=N, one row per id and frame, positive sizes, boxes
/// overlapping the 768x576 frame (1-based pixels).
fn check_results(path: &Path) -> Vec<MotRow> {
    check_results_n(path, N)
}

/// [`check_results`] for a run over the first `n` frames.
fn check_results_n(path: &Path, n: u32) -> Vec<MotRow> {
    let rows = read_rows(path).unwrap();
    assert!(!rows.is_empty(), "{}: no tracks", path.display());
    let mut seen = HashSet::new();
    for r in &rows {
        assert!((1..=n).contains(&r.frame), "{r:?}");
        assert!(r.id >= 1, "{r:?}");
        assert!(
            seen.insert((r.frame, r.id)),
            "duplicate id in a frame: {r:?}"
        );
        let [x, y, w, h] = r.bbox.tlwh();
        assert!(w > 0.0 && h > 0.0, "{r:?}");
        assert!(
            x < 769.0 && y < 577.0 && x + w > 1.0 && y + h > 1.0,
            "{r:?}"
        );
    }
    rows
}

#[test]
fn ocsort_on_frames_matches_tracking_the_reference_detections() {
    let Some(d) = data() else { return };
    let dir = common::temp_dir("track_e2e_ocsort");
    // The reference detections of the same frames, tracked from the file.
    let text = std::fs::read_to_string(&d.dets).unwrap();
    let subset: String = text
        .lines()
        .filter(|l| l.split(',').next().unwrap().parse::<u32>().unwrap() <= N)
        .map(|l| format!("{l}\n"))
        .collect();
    let ref_dets = dir.join("dets.txt");
    std::fs::write(&ref_dets, subset).unwrap();
    let ref_out = dir.join("ref.txt");
    let o = kestrel(&[
        "track",
        "--tracker",
        "ocsort",
        "--dets",
        s(&ref_dets),
        "--out",
        s(&ref_out),
        "--decimals",
        "4",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("tracks.txt");
    let o = track_frames(&d, "ocsort", &out, &["--decimals", "4"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains(&format!("{N} frames")), "{stdout}");
    assert!(stdout.contains("FPS") && stdout.contains("p99"), "{stdout}");
    let got = check_results(&out);
    let want = read_rows(&ref_out).unwrap();
    // The reference file holds 0-based pixels; the live run writes MOTChallenge's 1-based ones.
    let mut matched = 0;
    for w in &want {
        let wb = w.bbox.translated(1.0, 1.0);
        if got.iter().any(|g| {
            g.frame == w.frame && g.id == w.id && g.bbox.iou(&wb, Default::default()) >= 0.98
        }) {
            matched += 1;
        }
    }
    eprintln!(
        "{matched} of {} reference rows matched ({} live rows)",
        want.len(),
        got.len()
    );
    assert!(want.len() >= 40, "{}", want.len());
    assert!(
        matched as f64 >= 0.95 * want.len() as f64,
        "{matched} of {}",
        want.len()
    );
    assert!(
        (got.len() as f64) <= 1.05 * want.len() as f64,
        "{}",
        got.len()
    );
}

#[test]
fn bytetrack_on_frames_writes_jsonl_and_png_frames() {
    let Some(d) = data() else { return };
    let dir = common::temp_dir("track_e2e_bytetrack");
    let out = dir.join("tracks.txt");
    let jsonl = dir.join("tracks.jsonl");
    let render = dir.join("out.mp4");
    // No ffmpeg program: the renderer falls back to PNG frames in out_frames/.
    track_frames(
        &d,
        "bytetrack",
        &out,
        &[
            "--jsonl",
            s(&jsonl),
            "--render",
            s(&render),
            "--ffmpeg",
            "/nonexistent/ffmpeg",
        ],
    );
    let rows = check_results(&out);
    let recs = read_jsonl(&jsonl).unwrap();
    assert_eq!(recs.len(), N as usize);
    for (k, r) in recs.iter().enumerate() {
        assert_eq!(r.frame, k as u32 + 1);
        let (c, e, l) = (
            r.capture_ms.unwrap(),
            r.emit_ms.unwrap(),
            r.latency_ms.unwrap(),
        );
        assert!(c >= 0.0 && e >= c && l > 0.0, "{r:?}");
        // The three times are written to 3 decimals (JSON Lines rounding), each off by at most 0.0005.
        assert!((e - c - l).abs() <= 0.0015 + 1e-9, "{r:?}");
        // The JSON tracks are the tracks file's rows (0-based there, 1-based in the file).
        let in_file: Vec<&MotRow> = rows.iter().filter(|m| m.frame == r.frame).collect();
        assert_eq!(in_file.len(), r.tracks.len(), "frame {}", r.frame);
        for t in &r.tracks {
            let m = in_file.iter().find(|m| m.id == t.id as i64).unwrap();
            let b: BBox = t.bbox.translated(1.0, 1.0);
            assert!((m.bbox.x1 - b.x1).abs() < 0.006 && (m.bbox.y2 - b.y2).abs() < 0.011);
        }
    }
    assert!(!render.exists());
    let pngs = kestrel::io::frames::list_images(&dir.join("out_frames")).unwrap();
    assert_eq!(pngs.len(), N as usize);
    let first = image::open(&pngs[0]).unwrap();
    assert_eq!((first.width(), first.height()), (768, 576));
}

/// Every record has its capture and emit times (ms since the start, emit at or after capture, latency
/// their difference), emitted in frame order, so emit times never go back.
fn check_timing(recs: &[FrameRecord]) {
    let mut last_emit = 0.0;
    for r in recs {
        let (Some(c), Some(e), Some(l)) = (r.capture_ms, r.emit_ms, r.latency_ms) else {
            panic!("frame {}: a timing field is missing: {r:?}", r.frame);
        };
        assert!(c >= 0.0 && e >= c && l >= 0.0, "{r:?}");
        // The three times are written to 3 decimals (JSON Lines rounding), each off by at most 0.0005.
        assert!((e - c - l).abs() <= 0.0015 + 1e-9, "{r:?}");
        assert!(e >= last_emit, "{r:?}");
        last_emit = e;
    }
}

#[test]
fn lookback_streams_jsonl_to_stdout() {
    let Some(d) = data() else { return };
    let dir = common::temp_dir("track_e2e_lookback");
    let out = dir.join("tracks.txt");
    // A frame folder runs under the virtual clock: the detector's answers come at the frames its measured
    // time says, whatever else the machine is doing, so what follows holds on every run.
    let o = track_frames(
        &d,
        "lookback",
        &out,
        &["--jsonl", "-", "--frame-rate", "10"],
    );
    check_results(&out);
    let stdout = String::from_utf8(o.stdout).unwrap();
    let recs = parse_jsonl(&stdout, Path::new("<stdout>")).unwrap();
    assert_eq!(recs.len(), N as usize, "one line per frame");
    assert_eq!(stdout.lines().count(), N as usize);
    let frames: Vec<u32> = recs.iter().map(|r| r.frame).collect();
    assert_eq!(frames, (1..=N).collect::<Vec<_>>());
    check_timing(&recs);
    // The look-back tracker answers every frame from the detector's first answer on (tracks survive 10
    // frames without a fresh answer).
    let first = recs
        .iter()
        .position(|r| !r.tracks.is_empty())
        .expect("some tracks");
    let with = recs[first..]
        .iter()
        .filter(|r| !r.tracks.is_empty())
        .count();
    assert_eq!(with, recs.len() - first, "{first} {with}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("lookback:")
            && stderr.contains("FPS")
            && stderr.contains("; virtual clock"),
        "{stderr}"
    );
    assert!(
        stderr.contains("clock: virtual (the default on a file or a frame folder"),
        "{stderr}"
    );
}

/// The detector time the virtual clock used, from the line `kestrel track` prints ("... as with --det-ms
/// MS").
fn printed_det_ms(stderr: &str) -> String {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("clock: virtual"))
        .unwrap_or_else(|| panic!("no clock line: {stderr}"));
    line.rsplit("--det-ms ").next().unwrap().trim().to_string()
}

/// Issue 21 item 1: look-back on a video file gives the same tracks on every run whatever the machine's
/// load: byte-identical `--out` files without and with `--render`, and with a busy loop on another core;
/// the same as giving the measured detector time with `--det-ms`. `--realtime` runs the real clock and
/// says so.
#[test]
fn lookback_on_a_file_does_not_depend_on_machine_load() {
    let Some((d, video)) = video_data() else {
        return;
    };
    let dir = common::temp_dir("track_e2e_lookback_determinism");
    let run = |name: &str, extra: &[&str]| -> (Vec<u8>, String) {
        let out = dir.join(name);
        let mut args = vec![
            "track",
            "--video",
            s(&video),
            "--max-frames",
            "40",
            "--model",
            s(&d.model),
            "--arch",
            "yolox",
            "--classes",
            "person",
            "--tracker",
            "lookback-plus",
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        let o = kestrel(&args);
        // The clock's reasons go to stderr, the run's summary line to stdout: both are read.
        let stderr =
            String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{name}: {stderr}");
        (std::fs::read(&out).unwrap(), stderr)
    };
    let (plain, stderr) = run("plain.txt", &[]);
    assert!(!plain.is_empty());
    assert!(
        stderr.contains("clock: virtual (the default on a file or a frame folder")
            && stderr.contains("the fastest of 3 inferences after a warm-up"),
        "{stderr}"
    );
    let det_ms = printed_det_ms(&stderr);
    let render = dir.join("render.mp4");
    // The detector time is measured on every run and rounded up to whole frame periods; on a loaded
    // machine (the rest of the suite running beside this test) a measurement can land one period
    // higher. The tracks are then those of that detector time, and equal again with it given.
    let same_at = |name: &str, extra: &[&str], got: Vec<u8>, stderr: &str| {
        let measured = printed_det_ms(stderr);
        if measured == det_ms {
            assert!(
                plain == got,
                "{name}: the tracks changed at the same detector time"
            );
        } else {
            eprintln!("{name}: detector measured at {measured} ms (first run: {det_ms} ms)");
            let mut again: Vec<&str> = extra.to_vec();
            again.extend_from_slice(&["--det-ms", &det_ms]);
            let (got, _) = run(&format!("{name}-again.txt"), &again);
            assert!(
                plain == got,
                "{name}: the tracks changed at --det-ms {det_ms}"
            );
        }
    };
    let (rendered, stderr_rendered) = run("rendered.txt", &["--render", s(&render)]);
    same_at(
        "rendered",
        &["--render", s(&render)],
        rendered,
        &stderr_rendered,
    );
    // A busy loop on another core while the run goes.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let busy = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut x = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        })
    };
    let (loaded, stderr_loaded) = run("loaded.txt", &[]);
    same_at("loaded", &[], loaded, &stderr_loaded);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    busy.join().unwrap();
    let (given, stderr) = run("given.txt", &["--det-ms", &det_ms]);
    assert!(stderr.contains(&format!("clock: virtual (the default on a file or a frame folder: the same tracks on every run whatever the machine's load; --realtime paces the frames like a live camera); --det-ms {det_ms}")), "{stderr}");
    assert!(plain == given, "--det-ms {det_ms} changed the tracks");
    // A slower detector (answers 3 frames later than the measured one) changes them. Relative to the
    // measurement: on a loaded machine the measured time itself can be 300 ms.
    let slower_ms = format!("{}", det_ms.parse::<f64>().unwrap() + 300.0);
    let (slower, _) = run("slower.txt", &["--det-ms", &slower_ms]);
    assert!(
        plain != slower,
        "--det-ms {slower_ms} gave the tracks of {det_ms}"
    );
    let (_, stderr) = run("real.txt", &["--realtime"]);
    assert!(stderr.contains("clock: real (asked for"), "{stderr}");
    assert!(stderr.contains("; real clock"), "{stderr}");
}

/// Look-back straight from the video (no frame files): one timed JSON line per frame on stdout, each
/// written as its frame is done, and the tracks file at the end.
#[test]
fn lookback_on_video_streams_timed_jsonl_and_writes_tracks() {
    let Some((d, video)) = video_data() else {
        return;
    };
    const FRAMES: u32 = 30;
    let dir = common::temp_dir("track_e2e_lookback_video");
    let out = dir.join("tracks.txt");
    let n = FRAMES.to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args([
            "track",
            "--video",
            s(&video),
            "--max-frames",
            &n,
            "--model",
            s(&d.model),
        ])
        .args([
            "--arch",
            "yolox",
            "--classes",
            "person",
            "--tracker",
            "lookback",
        ])
        // Paced like a camera at the video's rate: unpaced, 30 decoded frames can all pass before the
        // detector's first answer when other tests share the cores, leaving no track to check.
        .args(["--realtime", "--jsonl", "-", "--out", s(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run kestrel");
    // Read line by line as the lines come, noting when each arrived.
    let mut lines = Vec::new();
    let mut arrived = Vec::new();
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        lines.push(line.unwrap());
        arrived.push(Instant::now());
    }
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    let recs = parse_jsonl(&text, Path::new("<stdout>")).unwrap();
    assert_eq!(recs.len(), FRAMES as usize, "one line per frame");
    let frames: Vec<u32> = recs.iter().map(|r| r.frame).collect();
    assert_eq!(frames, (1..=FRAMES).collect::<Vec<_>>());
    check_timing(&recs);
    // Streamed: the lines reached the pipe about as far apart as the frames were emitted (a run that
    // printed everything at the end would deliver them all at once).
    let span_emit = recs.last().unwrap().emit_ms.unwrap() - recs[0].emit_ms.unwrap();
    let span_seen = (arrived[arrived.len() - 1] - arrived[0]).as_secs_f64() * 1000.0;
    assert!(
        span_emit > 0.0 && span_seen >= 0.5 * span_emit,
        "emitted over {span_emit:.1} ms, received over {span_seen:.1} ms"
    );
    assert!(recs.iter().any(|r| !r.tracks.is_empty()), "some tracks");
    // The tracks file holds the same tracks (1-based pixels there).
    let rows = check_results_n(&out, FRAMES);
    let in_jsonl: usize = recs.iter().map(|r| r.tracks.len()).sum();
    assert_eq!(rows.len(), in_jsonl);
    assert!(
        stderr.contains(&format!("lookback: {FRAMES} frames")) && stderr.contains("p99"),
        "{stderr}"
    );
}

#[test]
fn video_renders_mp4_with_every_frame() {
    let Some((d, video)) = video_data() else {
        return;
    };
    let dir = common::temp_dir("track_e2e_video");
    let out = dir.join("tracks.txt");
    let render = dir.join("out.mp4");
    let n = N.to_string();
    let o = kestrel(&[
        "track",
        "--video",
        s(&video),
        "--max-frames",
        &n,
        "--model",
        s(&d.model),
        "--arch",
        "yolox",
        "--classes",
        "person",
        "--tracker",
        "sort",
        "--out",
        s(&out),
        "--render",
        s(&render),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check_results(&out);
    assert_eq!(
        kestrel::viz::video::probe_frame_count(&render).unwrap(),
        N as u64
    );
}

#[test]
fn bad_input_fails_cleanly() {
    let Some(d) = data() else { return };
    let dir = common::temp_dir("track_e2e_bad");
    // The look-back tracker needs frames.
    let o = kestrel(&[
        "track",
        "--tracker",
        "lookback",
        "--dets",
        s(&d.dets),
        "--out",
        s(&dir.join("x.txt")),
    ]);
    assert!(!o.status.success());
    // A missing model is named.
    let o = kestrel(&[
        "track",
        "--frames",
        s(&d.frames),
        "--model",
        "/nonexistent/model.onnx",
        "--arch",
        "yolox",
        "--tracker",
        "sort",
        "--out",
        s(&dir.join("x.txt")),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("/nonexistent/model.onnx"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!dir.join("x.txt").exists());
}

/// `--frames` with `--dets` and a look-back tracker replays the detection file under the virtual clock:
/// the rows are the library's (`kestrel::lookback::track_rows`, which tests/lookback/pipeline.rs checks),
/// and look-back parameters are set by name.
#[test]
fn lookback_replays_a_detection_file_like_the_library() {
    let Some(d) = data() else { return };
    let dir = common::temp_dir("track_e2e_replay");
    let out = dir.join("replay.txt");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "track",
            "--tracker",
            "lookback-plus",
            "--frames",
            s(&d.frames),
            "--dets",
            s(&d.dets),
            "--frame-rate",
            "10",
            "--skip",
            "4",
            "--out",
            s(&out),
        ];
        args.extend_from_slice(extra);
        kestrel(&args)
    };
    let o = run(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frames = kestrel::io::frames::list_images(&d.frames).unwrap();
    let lib = kestrel::lookback::track_rows(
        &frames,
        &d.dets,
        kestrel::lookback::Mode::LookbackPlus,
        4,
        10.0,
    )
    .unwrap();
    let cli = read_rows(&out).unwrap();
    assert_eq!(cli.len(), lib.len());
    for (a, b) in cli.iter().zip(&lib) {
        assert_eq!((a.frame, a.id), (b.frame, b.id));
        let (p, q) = (a.bbox.tlwh(), b.bbox.tlwh());
        // The file keeps 2 decimals.
        assert!(
            p.iter().zip(q).all(|(x, y)| (x - y).abs() <= 0.006),
            "{a:?} vs {b:?}"
        );
    }
    // Streaming outputs of the replay: JSON lines with the virtual clock's times (frame k read at
    // k / 10 s, output at once) and one drawn frame per frame (PNG frames: no ffmpeg here).
    let jsonl = dir.join("replay.jsonl");
    let render = dir.join("replay.mp4");
    let o = run(&[
        "--max-frames",
        "12",
        "--jsonl",
        s(&jsonl),
        "--render",
        s(&render),
        "--ffmpeg",
        "/nonexistent/ffmpeg",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 12);
    for (k, v) in lines.iter().enumerate() {
        assert_eq!(v["frame"], k as u64 + 1);
        let capture = v["capture_ms"].as_f64().unwrap();
        assert!((capture - 100.0 * k as f64).abs() < 1e-9, "{v}");
        assert_eq!(v["emit_ms"].as_f64().unwrap(), capture);
        assert_eq!(v["latency_ms"].as_f64().unwrap(), 0.0);
    }
    let pngs = kestrel::io::frames::list_images(&dir.join("replay_frames")).unwrap();
    assert_eq!(pngs.len(), 12);
    assert_eq!(
        image::image_dimensions(&pngs[0]).unwrap(),
        image::image_dimensions(&frames[0]).unwrap()
    );
    // A look-back parameter by name changes the run; a wrong name is an error naming it.
    let o = run(&[
        "--set",
        "plus.keep_alive_answers=0",
        "--set",
        "keep_alive=0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_ne!(read_rows(&out).unwrap().len(), lib.len());
    let o = run(&["--set", "plus.points_typo=3"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("plus.points_typo"));
    // A tracker by detection with --frames and --dets is refused with the reason.
    let o = kestrel(&[
        "track",
        "--tracker",
        "sort",
        "--frames",
        s(&d.frames),
        "--dets",
        s(&d.dets),
        "--out",
        s(&dir.join("sort.txt")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("give --dets FILE alone"));
}

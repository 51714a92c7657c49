//! lookback-plus keeps identities as well as ByteTrack does (issue 21 item 2), measured as the issue
//! states its goals:
//!
//! - on vtest (people, 10 fps) with the staged YOLOX-Nano detections of the first 300 frames
//!   (`reference/vtest_features/vtest795_dets.txt`) replayed under the virtual clock over the first 300
//!   frames decoded from the video, lookback-plus at skips 0 and 4 makes at most 1.2x ByteTrack's number of
//!   ids and of ids output in fewer than 20 frames, ByteTrack run here on the same detections;
//! - on the demo scene (`kestrel demo`'s, D = 30 ms), lookback-plus at skip 0 has at least every-frame's
//!   IDF1 and HOTA, and at skip 4 an IDF1 within 5 points of its skip 0's (80.44 % against 84.86 %; 78.02
//!   % against 84.47 % without the velocity gate, which the last test shows).
//!
//! docs/lookback-identity.md has the figures and the causes counted.

use crate::common;

use kestrel::detect::source::FrameSource;
use kestrel::io::mot::read_detections;
use kestrel::lookback::demo::{DemoConfig, NoProgress, run_demo};
use kestrel::lookback::{Clock, FileDetector, FrameFolder, Mode, RunConfig, run_virtual};
use kestrel::trackers::{TrackerKind, TrackerSetup};
use std::collections::HashMap;
use std::path::Path;

/// Frames of the vtest measurement (the issue's).
const FRAMES: usize = 300;
const FPS: f64 = 10.0;

/// Number of ids, and of ids output in fewer than 20 frames, of `(frame, id)` rows.
fn ids_and_short(rows: impl Iterator<Item = (u32, i64)>) -> (usize, usize) {
    let mut len: HashMap<i64, usize> = HashMap::new();
    for (_, id) in rows {
        *len.entry(id).or_default() += 1;
    }
    (len.len(), len.values().filter(|&&n| n < 20).count())
}

/// Ids and short tracks of `mode` at `skip` over the first [`FRAMES`] frames decoded from the video.
fn lookback_ids(video: &Path, dets: &Path, mode: Mode, skip: u32) -> (usize, usize) {
    let cfg = RunConfig::new(
        mode,
        skip,
        Clock::Virtual {
            fps: FPS,
            detector_ms: None,
        },
    );
    let src = FrameSource::video(video, 4).unwrap();
    let images = src.take(FRAMES).map(|f| f.map(|(_, img)| img));
    let mut frames = FrameFolder::from_stream(images, FRAMES, &cfg, false);
    let mut det = FileDetector::from_file(dets).unwrap();
    let rows = run_virtual(&mut frames, &mut det, &cfg).unwrap().rows();
    ids_and_short(rows.iter().map(|r| (r.frame, r.id)))
}

/// ByteTrack's ids and short tracks on the detections of the first [`FRAMES`] frames.
fn bytetrack_ids(dets: &Path) -> (usize, usize) {
    let all = read_detections(dets, &Default::default()).unwrap();
    let mut tracker = TrackerSetup::new(TrackerKind::ByteTrack)
        .config(Some(FPS))
        .unwrap()
        .build();
    let mut out = Vec::new();
    for f in 1..=FRAMES as u32 {
        for t in tracker.update(all.get(f)) {
            out.push((f, t.id as i64));
        }
    }
    ids_and_short(out.into_iter())
}

#[test]
fn lookback_plus_keeps_identities_as_bytetrack_does_on_vtest() {
    let (Some(video), Some(dets)) = (
        common::data("video/vtest_h264.mp4"),
        common::data("reference/vtest_features/vtest795_dets.txt"),
    ) else {
        return;
    };
    if !kestrel::viz::video::ffmpeg_available(Path::new("ffmpeg")) {
        common::skip("ffmpeg is not installed (apt-get install ffmpeg)");
        return;
    }
    let (bt_ids, bt_short) = bytetrack_ids(&dets);
    eprintln!("bytetrack: {bt_ids} ids, {bt_short} shorter than 20 frames");
    // `kestrel track --tracker bytetrack` on the same detections (docs/lookback-identity.md).
    assert_eq!((bt_ids, bt_short), (19, 5));
    for skip in [0, 4] {
        let (ids, short) = lookback_ids(&video, &dets, Mode::LookbackPlus, skip);
        eprintln!("lookback-plus skip {skip}: {ids} ids, {short} shorter than 20 frames");
        assert!(
            ids as f64 <= 1.2 * bt_ids as f64,
            "skip {skip}: {ids} ids against ByteTrack's {bt_ids}"
        );
        assert!(
            short as f64 <= 1.2 * bt_short as f64,
            "skip {skip}: {short} short tracks against ByteTrack's {bt_short}"
        );
    }
}

/// every-frame's (HOTA, IDF1) at skip 0 and lookback-plus's at skips 0 and 4, on the demo scene, with
/// lookback-plus's parameters `set` on top of the defaults; `name` is the run's own output folder (the
/// tests run in parallel).
fn demo_scores(name: &str, set: &[(&str, &str)]) -> [(f64, f64); 3] {
    let out = common::temp_dir(name);
    let mut cfg = DemoConfig::full(&out);
    for (k, v) in set {
        cfg.params.set(k, v).unwrap();
    }
    cfg.modes = vec![Mode::LookbackPlus, Mode::EveryFrame];
    cfg.skips = vec![0, 4];
    cfg.video = false;
    let r = run_demo(&cfg, &NoProgress).unwrap();
    let get = |mode: &str, skip: u32| {
        let run = r
            .runs
            .iter()
            .find(|x| x.mode == mode && x.skip == skip)
            .unwrap();
        eprintln!(
            "{mode} skip {skip}: HOTA {:.2} % IDF1 {:.2} %",
            run.hota * 100.0,
            run.idf1 * 100.0
        );
        (run.hota, run.idf1)
    };
    [
        get("every-frame", 0),
        get("lookback-plus", 0),
        get("lookback-plus", 4),
    ]
}

#[test]
fn lookback_plus_keeps_identities_on_the_demo_scene() {
    let [(ef_hota, ef_idf1), (hota0, idf1_0), (hota4, idf1_4)] =
        demo_scores("lookback-identity-demo", &[]);
    let near = |a: f64, b: f64| (a - b).abs() < 5e-5;
    // The scene and its detector are seeded and the clock virtual: every-frame's figures are the
    // report's, and lookback-plus's those measured in docs/lookback-identity.md.
    assert!(near(ef_hota, 0.7012) && near(ef_idf1, 0.7861));
    assert!(
        near(hota0, 0.7880) && near(idf1_0, 0.8486),
        "{hota0} {idf1_0}"
    );
    assert!(
        near(hota4, 0.6607) && near(idf1_4, 0.8044),
        "{hota4} {idf1_4}"
    );
    assert!(
        hota0 >= ef_hota,
        "HOTA at skip 0: {hota0} < every-frame's {ef_hota}"
    );
    assert!(
        idf1_0 >= ef_idf1,
        "IDF1 at skip 0: {idf1_0} < every-frame's {ef_idf1}"
    );
    // Before the identity work: IDF1 73.16 % at skip 0 and 74.00 % at skip 4.
    assert!(idf1_4 > 0.7400, "IDF1 at skip 4: {idf1_4}");
}

#[test]
fn lookback_plus_idf1_at_skip_4_within_5_points_of_skip_0() {
    let [_, (_, idf1_0), (_, idf1_4)] = demo_scores("lookback-identity-gap", &[]);
    assert!(
        idf1_4 >= idf1_0 - 0.05,
        "IDF1 at skip 4: {idf1_4}, more than 5 points below skip 0's {idf1_0}"
    );
    // What closes the gap is the velocity gate (docs/lookback-identity.md): without it, 78.02 % against
    // 84.47 %, 6.45 points.
    let [_, (_, off0), (_, off4)] =
        demo_scores("lookback-identity-gap-off", &[("plus.velocity_gate", "0")]);
    let near = |a: f64, b: f64| (a - b).abs() < 5e-5;
    assert!(near(off0, 0.8447) && near(off4, 0.7802), "{off0} {off4}");
    assert!(
        off4 < off0 - 0.05,
        "without the gate: {off4} against {off0}"
    );
}

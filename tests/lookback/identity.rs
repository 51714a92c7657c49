//! lookback-plus keeps identities (issue 21 item 2): on vtest (10 fps, people) with the staged YOLOX-Nano
//! detections of the first 300 frames (`reference/vtest_features/vtest795_dets.txt`), under the virtual
//! clock, lookback-plus makes at most 1.2x ByteTrack's number of ids and of tracks shorter than 20 frames,
//! ByteTrack run here on the same detections. The published `lookback` is measured beside it, unchanged.

use crate::common;

use kestrel::detect::source::FrameSource;
use kestrel::io::mot::{MotRow, read_detections};
use kestrel::lookback::{Clock, FileDetector, FrameFolder, Mode, RunConfig, run_virtual};
use kestrel::trackers::{TrackerKind, TrackerSetup};
use std::collections::HashMap;
use std::path::Path;

/// Frames of the measurement (the figure).
const FRAMES: usize = 300;
const FPS: f64 = 10.0;

/// Number of ids, and of ids output in fewer than 20 frames.
fn ids_and_short(rows: impl Iterator<Item = (u32, i64)>) -> (usize, usize) {
    let mut len: HashMap<i64, usize> = HashMap::new();
    for (_, id) in rows {
        *len.entry(id).or_default() += 1;
    }
    (len.len(), len.values().filter(|&&n| n < 20).count())
}

/// The lookback-plus (or lookback) rows at `skip` over the first [`FRAMES`] frames decoded from the video.
fn lookback_rows(video: &Path, dets: &Path, mode: Mode, skip: u32) -> Vec<MotRow> {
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
    run_virtual(&mut frames, &mut det, &cfg).unwrap().rows()
}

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
#[ignore = "issue 21 item 2 in progress: the ByteTrack mechanisms (plus.high_score, plus.birth_score, \
            plus.confirm) are off by default until measured; this asserts the goal"]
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
    let mut plus = Vec::new();
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        for skip in [0, 4] {
            let rows = lookback_rows(&video, &dets, mode, skip);
            let (ids, short) = ids_and_short(rows.iter().map(|r| (r.frame, r.id)));
            eprintln!(
                "{} skip {skip}: {ids} ids, {short} shorter than 20 frames",
                mode.name()
            );
            if mode == Mode::LookbackPlus {
                plus.push((skip, ids, short));
            }
        }
    }
    for (skip, ids, short) in plus {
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

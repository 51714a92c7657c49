//! The look-back engine's frame step reuses its buffers: once warmed up on a sequence, a frame of
//! `lookback` or `lookback-plus` allocates exactly once, for the `Vec<Track>` of the frame it outputs (none
//! for a frame without tracks) — the motion step, the association of an answer, births, keep-alive and
//! the motion log allocate nothing. Counted with a wrapping global allocator over vtest (people entering
//! and leaving: births and ends of tracks all along) with YOLOX-Nano's detections, the clock replayed as
//! the virtual clock does it.
mod common;
mod counting;

use kestrel::lookback::{Engine, FileDetector, LookbackParams, Mode, PreparedFrames};
use kestrel::types::Track;
use std::sync::atomic::Ordering;

use counting::ALLOCS;

/// The counter is global: the tests of this file take turns, so that neither counts the other's
/// allocations.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// One pass over the sequence at `skip`, as the virtual clock orders the calls: the detector takes frames
/// 0, s+1, 2(s+1), ...; the answer for frame `j` is applied at frame `j + s + 1`, before that frame is
/// offered. Returns the allocations counted during the pass and how many frames it output with tracks.
fn pass(
    e: &mut Engine,
    frames: &PreparedFrames,
    skip: usize,
    out: &mut Vec<(usize, Vec<Track>)>,
) -> (usize, usize) {
    let dets = frames.detections();
    let stride = skip + 1;
    let (mut allocs, mut with_tracks) = (0, 0);
    for k in 0..dets.len() {
        out.clear();
        let before = ALLOCS.load(Ordering::Relaxed);
        e.begin_frame(k, frames);
        if k >= stride && k % stride == 0 {
            e.apply_detections(k - stride, &dets[k - stride], frames);
        }
        if k % stride == 0 {
            e.detector_frame(k);
        }
        e.end_frame(k, frames, out);
        allocs += ALLOCS.load(Ordering::Relaxed) - before;
        with_tracks += out.iter().filter(|(_, t)| !t.is_empty()).count();
    }
    (allocs, with_tracks)
}

/// vtest's frames and YOLOX-Nano's detections of them (`None`, with the reason printed, without the data).
fn vtest() -> Option<(Vec<std::path::PathBuf>, FileDetector)> {
    let dir = common::data("video/vtest_frames")?;
    let dets = common::data("reference/yolox_vtest/vtest_dets.txt")?;
    let paths = kestrel::io::frames::list_images(&dir).unwrap();
    Some((paths, FileDetector::from_file(&dets).unwrap()))
}

#[test]
fn a_warm_frame_allocates_only_its_output() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some((paths, mut det)) = vtest() else {
        return;
    };
    let params = LookbackParams::default();
    let frames = PreparedFrames::new(&paths, params.lk.max_level, &mut det).unwrap();
    let mut out = Vec::with_capacity(4);
    for mode in [Mode::Lookback, Mode::LookbackPlus] {
        for skip in [1, 4] {
            let mut e = Engine::new(mode, params.clone(), 10.0);
            // Two passes grow every buffer to the largest size the sequence asks for.
            for _ in 0..2 {
                pass(&mut e, &frames, skip, &mut out);
                e.reset();
            }
            let (allocs, outputs) = pass(&mut e, &frames, skip, &mut out);
            eprintln!(
                "{mode} skip {skip}: {allocs} allocations over {} frames, {outputs} outputs with tracks",
                paths.len()
            );
            assert!(
                outputs > 90,
                "{mode} skip {skip}: {outputs} frames with tracks"
            );
            assert_eq!(
                allocs, outputs,
                "{mode} skip {skip}: allocations beyond one per output"
            );
        }
    }
}

/// `LiveTracker::step` (the loop a program steps itself) keeps the engine's claim: it builds each frame's
/// pyramid into a slot of its ring, so a warm step allocates only the tracks it returns.
#[test]
fn a_warm_live_step_allocates_only_its_output() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    use kestrel::flow::{GrayImage, rgb_to_gray};
    use kestrel::lookback::{DetectorSource, LiveTracker};
    let Some((paths, mut det)) = vtest() else {
        return;
    };
    let gray: Vec<GrayImage> = paths
        .iter()
        .map(|p| {
            let mut g = GrayImage::new();
            rgb_to_gray(&kestrel::io::frames::load_rgb(p).unwrap(), &mut g);
            g
        })
        .collect();
    let empty = image::RgbImage::new(0, 0);
    let answers: Vec<_> = (0..gray.len())
        .map(|k| det.detect(k, &empty).unwrap())
        .collect();
    let skip = 4;
    let stride = skip + 1;
    let mut live =
        LiveTracker::new(Mode::LookbackPlus, LookbackParams::default(), 10.0, stride).unwrap();
    let mut counted = (0, 0);
    for pass in 0..3 {
        live.reset();
        let (mut allocs, mut outputs) = (0, 0);
        for (k, g) in gray.iter().enumerate() {
            let due =
                (k >= stride && k % stride == 0).then(|| (k - stride, &answers[k - stride][..]));
            let before = ALLOCS.load(Ordering::Relaxed);
            let n = live.step(g, k % stride == 0, due).unwrap().len();
            allocs += ALLOCS.load(Ordering::Relaxed) - before;
            outputs += usize::from(n > 0);
        }
        if pass == 2 {
            counted = (allocs, outputs);
        }
    }
    let (allocs, outputs) = counted;
    eprintln!(
        "live lookback-plus skip {skip}: {allocs} allocations, {outputs} outputs with tracks"
    );
    assert!(outputs > 90, "{outputs} frames with tracks");
    assert_eq!(allocs, outputs, "allocations beyond one per output");
}

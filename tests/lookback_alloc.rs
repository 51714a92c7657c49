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

#[test]
fn a_warm_frame_allocates_only_its_output() {
    let (Some(dir), Some(dets)) = (
        common::data("video/vtest_frames"),
        common::data("reference/yolox_vtest/vtest_dets.txt"),
    ) else {
        return;
    };
    let paths = kestrel::io::frames::list_images(&dir).unwrap();
    let mut det = FileDetector::from_file(&dets).unwrap();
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

//! The trackers' per-frame path reuses its buffers: once warmed up on a sequence, `update` allocates only
//! when the number of live tracks or detections exceeds anything seen before (a buffer growing), never per
//! frame. Counted with a wrapping global allocator over MOT17-04's val-half detections (the crowded one);
//! OC-SORT also over MOT17-13's (tracks found again after gaps: its re-update runs) and with `use_byte` on the
//! MOT17/mini detections (low scores: its BYTE round runs).
mod common;
mod counting;

use kestrel::io::mot::{DetOptions, read_detections};
use kestrel::trackers::{
    ByteTrack, ByteTrackParams, OcSort, OcSortParams, Sort, SortParams, Tracker,
};
use std::sync::atomic::Ordering;

use counting::ALLOCS;

fn frames_of(path: &std::path::Path) -> Vec<Vec<kestrel::Detection>> {
    let dets = read_detections(path, &DetOptions::default()).unwrap();
    dets.frames().map(|f| dets.get(f).to_vec()).collect()
}

fn allocations_after_warmup(
    tracker: &mut dyn Tracker,
    frames: &[Vec<kestrel::Detection>],
) -> (usize, usize) {
    // Warm up twice over the sequence: every buffer reaches its largest size on the first pass.
    for f in frames {
        tracker.update(f);
    }
    tracker.reset();
    for f in frames {
        tracker.update(f);
    }
    tracker.reset();
    let before = ALLOCS.load(Ordering::Relaxed);
    for f in frames {
        std::hint::black_box(tracker.update(f).len());
    }
    (ALLOCS.load(Ordering::Relaxed) - before, frames.len())
}

#[test]
fn no_allocation_per_frame() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let frames = frames_of(&data.join("MOT17/val_half/MOT17-04-FRCNN/det/det.txt"));
    let mut bt = ByteTrack::new(ByteTrackParams {
        track_thresh: 0.6,
        match_thresh: 0.9,
        ..Default::default()
    });
    let (n, f) = allocations_after_warmup(&mut bt, &frames);
    eprintln!("bytetrack: {n} allocations over {f} frames after warm-up");
    assert_eq!(n, 0, "ByteTrack allocated {n} times in {f} frames");
    let mut sort = Sort::new(SortParams::default());
    let (n, f) = allocations_after_warmup(&mut sort, &frames);
    eprintln!("sort: {n} allocations over {f} frames after warm-up");
    assert_eq!(n, 0, "SORT allocated {n} times in {f} frames");
    let mut oc = OcSort::new(OcSortParams::default());
    let (n, f) = allocations_after_warmup(&mut oc, &frames);
    eprintln!("ocsort: {n} allocations over {f} frames after warm-up");
    assert_eq!(n, 0, "OC-SORT allocated {n} times in {f} frames");
    let frames = frames_of(&data.join("MOT17/val_half/MOT17-13-FRCNN/det/det.txt"));
    let (n, f) = allocations_after_warmup(&mut oc, &frames);
    eprintln!("ocsort (MOT17-13): {n} allocations over {f} frames after warm-up");
    assert_eq!(
        n, 0,
        "OC-SORT allocated {n} times in {f} frames of MOT17-13"
    );
    let frames = frames_of(&data.join("MOT17/mini/MOT17-13-FRCNN/det/det.txt"));
    let mut oc = OcSort::new(OcSortParams {
        use_byte: true,
        ..Default::default()
    });
    let (n, f) = allocations_after_warmup(&mut oc, &frames);
    eprintln!("ocsort use_byte (mini MOT17-13): {n} allocations over {f} frames after warm-up");
    assert_eq!(n, 0, "OC-SORT (use_byte) allocated {n} times in {f} frames");
}

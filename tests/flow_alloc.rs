//! The per-frame flow path allocates nothing after warm-up: a counting global allocator (this test binary
//! only) watches pyramid building, corners, LK (with the forward-backward check), RANSAC and camera-motion
//! estimation over real frames.

mod common;

use kestrel::flow::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

struct State {
    pyr: [Pyramid; 2],
    cws: CornerWorkspace,
    lws: LkWorkspace,
    mws: MotionWorkspace,
    cmc: CmcWorkspace,
    corners: Vec<Point2>,
    res: Vec<LkResult>,
    src: Vec<Point2>,
    dst: Vec<Point2>,
    inliers: Vec<bool>,
}

/// One frame of a tracker's flow work: new pyramid, corners in the previous frame, LK, global motion.
fn frame(st: &mut State, img: &GrayImage, k: usize) {
    let (a, b) = st.pyr.split_at_mut(1);
    let (prev, next) = if k % 2 == 0 {
        (&mut b[0], &mut a[0])
    } else {
        (&mut a[0], &mut b[0])
    };
    next.build(img, 3);
    if k == 0 {
        return;
    }
    good_features_to_track(
        prev.base(),
        &CornerParams::default(),
        None,
        &mut st.cws,
        &mut st.corners,
    );
    let lk = LkParams {
        fb_threshold: Some(1.0),
        ..LkParams::default()
    };
    track_points(prev, next, &st.corners, &lk, &mut st.lws, &mut st.res);
    st.src.clear();
    st.dst.clear();
    for (c, r) in st.corners.iter().zip(&st.res) {
        if r.found {
            st.src.push(*c);
            st.dst.push(r.point);
        }
    }
    for model in [MotionModel::Similarity, MotionModel::Homography] {
        estimate_motion_into(
            &st.src,
            &st.dst,
            model,
            &RansacParams::default(),
            &mut st.mws,
            &mut st.inliers,
        );
    }
    let boxes = [kestrel::BBox::new(100.0, 100.0, 200.0, 300.0)];
    estimate_camera_motion(prev, next, &boxes, &CmcParams::default(), &mut st.cmc);
}

#[test]
fn per_frame_flow_does_not_allocate_after_warm_up() {
    let Some(dir) = common::data("reference/opencv_lk/frames") else {
        return;
    };
    let frames: Vec<GrayImage> = (1..=6)
        .map(|k| {
            let mut g = GrayImage::new();
            load_frame(&dir.join(format!("{k:06}.png")), &mut g).unwrap();
            g
        })
        .collect();
    let mut st = State {
        pyr: [Pyramid::new(), Pyramid::new()],
        cws: CornerWorkspace::default(),
        lws: LkWorkspace::default(),
        mws: MotionWorkspace::default(),
        cmc: CmcWorkspace::default(),
        corners: Vec::new(),
        res: Vec::new(),
        src: Vec::new(),
        dst: Vec::new(),
        inliers: Vec::new(),
    };
    // Warm-up: one pass over the frames grows every buffer to its working size.
    for (k, f) in frames.iter().enumerate() {
        frame(&mut st, f, k);
    }
    // The counter sees allocations (a fresh workspace allocates).
    ALLOCS.store(0, Ordering::Relaxed);
    COUNTING.store(true, Ordering::Relaxed);
    let mut fresh = CornerWorkspace::default();
    good_features_to_track(
        &frames[0],
        &CornerParams::default(),
        None,
        &mut fresh,
        &mut Vec::new(),
    );
    COUNTING.store(false, Ordering::Relaxed);
    assert!(ALLOCS.load(Ordering::Relaxed) > 0);
    ALLOCS.store(0, Ordering::Relaxed);
    COUNTING.store(true, Ordering::Relaxed);
    for (k, f) in frames.iter().enumerate() {
        frame(&mut st, f, k + 1);
    }
    COUNTING.store(false, Ordering::Relaxed);
    let n = ALLOCS.load(Ordering::Relaxed);
    assert!(!st.res.is_empty() && st.res.iter().filter(|r| r.found).count() > 400);
    assert_eq!(
        n,
        0,
        "{n} allocations in {} frames after warm-up",
        frames.len()
    );
}

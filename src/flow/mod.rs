//! Sparse optical flow on plain grayscale buffers: pyramids, Shi-Tomasi corners, pyramidal Lucas-Kanade and
//! global (camera) motion, with OpenCV's semantics and, where it matters for agreement, its fixed-point
//! arithmetic.
//!
//! The pieces follow a frame through a tracker:
//!
//! - [`gray`]: [`GrayImage`] and [`rgb_to_gray`] (BT.601 with OpenCV's rounding); the `image` crate is used
//!   only at the edges.
//! - [`pyramid`]: [`Pyramid`] — `pyrDown` levels with reflect-101 borders and their Scharr derivatives, built
//!   once per frame and shared by every consumer.
//! - [`gradient`]: Scharr / Sobel 3x3 derivatives.
//! - [`corners`]: [`good_features_to_track`] (Shi-Tomasi or Harris).
//! - [`lk`]: [`track_points`] — pyramidal iterative Lucas-Kanade (`calcOpticalFlowPyrLK`), optional
//!   forward-backward check.
//! - [`sequence`]: [`SequenceTracker`] (points through a folder of frames) and the CSV formats of
//!   `kestrel flow`.
//! - [`global`]: [`estimate_motion`] (RANSAC + least squares; translation, similarity, affine, homography),
//!   [`estimate_camera_motion`], and the compensation helpers [`warp_box`], [`warp_xyah_state`],
//!   [`warp_botsort_state`].
//!
//! Every per-frame function writes into caller-owned outputs and a workspace struct, so a tracker that calls
//! them every frame allocates nothing after the first frames (`tests/flow_alloc.rs`).
//!
//! ```
//! use kestrel::flow::*;
//! let mut a = GrayImage::filled(96, 96, 0);
//! for y in 30..60 { for x in 30..60 { a.data[y * 96 + x] = 200; } }
//! // The same square one pixel to the right.
//! let mut b = GrayImage::filled(96, 96, 0);
//! for y in 30..60 { for x in 31..61 { b.data[y * 96 + x] = 200; } }
//! let (mut pa, mut pb) = (Pyramid::new(), Pyramid::new());
//! pa.build(&a, 3);
//! pb.build(&b, 3);
//! let mut corners = Vec::new();
//! good_features_to_track(pa.base(), &CornerParams::default(), None, &mut CornerWorkspace::default(), &mut corners);
//! let mut tracked = Vec::new();
//! track_points(&pa, &pb, &corners, &LkParams::default(), &mut LkWorkspace::default(), &mut tracked);
//! assert!(tracked.iter().all(|r| r.found && (r.point.x - 1.0 - corners[0].x).abs() < 40.0));
//! ```

pub mod corners;
pub mod global;
pub mod gradient;
pub mod gray;
pub mod lk;
pub mod pyramid;
pub mod sequence;

pub use corners::{CornerParams, CornerWorkspace, corners_masked, good_features_to_track};
pub use global::{
    CmcParams, CmcWorkspace, MotionModel, MotionWorkspace, RansacParams, Transform,
    estimate_camera_motion, estimate_motion, estimate_motion_into, warp_botsort_state, warp_box,
    warp_gray, warp_xyah_state,
};
pub use gray::{GrayImage, rgb_to_gray};
pub use lk::{
    LkParams, LkResult, LkWorkspace, effective_max_level, track_points, track_points_par,
};
pub use pyramid::{Level, Pyramid, pyr_down};
pub use sequence::{
    FlowRow, SequenceTracker, load_frame, parse_points_csv, read_points_csv, write_flow_csv,
};

/// A point in image coordinates: 0-based, pixel centres at integers (OpenCV's convention), `f32` like
/// OpenCV's `Point2f`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point2 {
    /// Column.
    pub x: f32,
    /// Row.
    pub y: f32,
}

impl Point2 {
    /// A point at (x, y).
    pub const fn new(x: f32, y: f32) -> Self {
        Point2 { x, y }
    }
}

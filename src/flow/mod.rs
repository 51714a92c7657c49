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
//! - [`transform`]: [`Transform`] (translation, similarity, affine, homography) and [`warp_gray`].
//! - [`ransac`]: [`estimate_motion`] (RANSAC + least squares) from point correspondences.
//! - [`global`]: camera-motion compensation: [`estimate_camera_motion`] between two frames, and
//!   [`warp_box`], [`warp_xyah_state`], [`warp_botsort_state`] to apply it.
//!
//! Every per-frame function writes into caller-owned outputs and a workspace struct, so a tracker that calls
//! them every frame allocates nothing after the first frames (`tests/flow_alloc.rs`).
//!
//! ```
//! use kestrel::flow::*;
//! let mut a = GrayImage::filled(96, 96, 0);
//! for y in 30..60 { for x in 30..60 { a.data[y * 96 + x] = 200; } }
//! // The same square moved 2 px right and 1 px down.
//! let mut b = GrayImage::filled(96, 96, 0);
//! for y in 31..61 { for x in 32..62 { b.data[y * 96 + x] = 200; } }
//! let (mut pa, mut pb) = (Pyramid::new(), Pyramid::new());
//! pa.build(&a, 3);
//! pb.build(&b, 3);
//! let mut corners = Vec::new();
//! good_features_to_track(pa.base(), &CornerParams::default(), None, &mut CornerWorkspace::default(), &mut corners);
//! assert_eq!(corners.len(), 4); // the square's corners
//! let mut tracked = Vec::new();
//! track_points(&pa, &pb, &corners, &LkParams::default(), &mut LkWorkspace::default(), &mut tracked);
//! for (c, r) in corners.iter().zip(&tracked) {
//!     assert!(r.found);
//!     assert!((r.point.x - c.x - 2.0).abs() < 0.01 && (r.point.y - c.y - 1.0).abs() < 0.01, "{c:?} -> {r:?}");
//! }
//! //! ```

pub mod corners;
pub mod global;
pub mod gradient;
pub mod gray;
pub mod lk;
pub mod pyramid;
pub mod ransac;
pub mod sequence;
pub mod transform;

pub use corners::{CornerParams, CornerWorkspace, corners_masked, good_features_to_track};
pub use global::{
    CmcParams, CmcWorkspace, estimate_camera_motion, warp_botsort_state, warp_box, warp_xyah_state,
};
pub use gray::{GrayImage, rgb_to_gray};
pub use lk::{
    LkParams, LkResult, LkWorkspace, effective_max_level, track_points, track_points_par,
};
pub use pyramid::{Level, Pyramid, pyr_down};
pub use ransac::{
    MotionModel, MotionWorkspace, RansacParams, estimate_motion, estimate_motion_into,
};
pub use sequence::{
    FlowRow, SequenceTracker, load_frame, parse_points_csv, read_points_csv, write_flow_csv,
};
pub use transform::{Transform, warp_gray};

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

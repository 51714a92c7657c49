//! Motion models: the Kalman filters of SORT (7-state u,v,s,r) and DeepSORT/ByteTrack (8-state x,y,a,h).
//!
//! Both are fixed-size (plain arrays, no allocation) and follow their reference implementations operation
//! for operation, so the trackers built on them reproduce the original outputs:
//!
//! - [`SortKalman`]: SORT's constant-velocity filter on centre, area and aspect ratio, configured exactly as
//!   `abewley/sort` configures `filterpy.kalman.KalmanFilter` (Joseph-form update).
//! - [`XyahKalman`]: the DeepSORT / ByteTrack filter on centre, aspect ratio and height with noise scaled by
//!   the height, plus the Mahalanobis [`XyahKalman::gating_distance`] and the [`CHI2INV95`] gate table.
//! - [`XywhKalman`]: BoT-SORT's variant of it on centre, width and height (noise scaled by the width for
//!   horizontal terms, by the height for vertical ones).

pub mod kalman_sort;
pub mod kalman_xyah;
pub mod kalman_xywh;

pub use kalman_sort::SortKalman;
pub use kalman_xyah::{CHI2INV95, XyahGate, XyahKalman, XyahState};
pub use kalman_xywh::{XywhKalman, XywhState};

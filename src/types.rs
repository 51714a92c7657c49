//! The plain data that flows between stages: detections in, tracks out.

use crate::geometry::BBox;
use serde::{Deserialize, Serialize};

/// One detector output in one frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Detection {
    /// The box, in pixels of the original image.
    pub bbox: BBox,
    /// Detector confidence (scale depends on the detector; YOLO-family scores are in [0, 1]).
    pub score: f64,
    /// Class index (COCO index for YOLO detectors; -1 when the source has none).
    pub class: i32,
    /// Appearance embedding (L2-normalised) for re-identification, when computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub embedding: Option<Vec<f32>>,
}

impl Detection {
    /// A detection without class or embedding.
    pub fn new(bbox: BBox, score: f64) -> Self {
        Detection {
            bbox,
            score,
            class: -1,
            embedding: None,
        }
    }

    /// A detection with a class index.
    pub fn with_class(bbox: BBox, score: f64, class: i32) -> Self {
        Detection {
            bbox,
            score,
            class,
            embedding: None,
        }
    }
}

/// Life-cycle state of a track.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum TrackState {
    /// Born but not yet confirmed (ByteTrack's unconfirmed, SORT before min_hits).
    #[default]
    Tentative,
    /// Confirmed and matched recently.
    Tracked,
    /// Not matched in the latest frames, kept for re-association.
    Lost,
    /// Ended; will not be output or matched again.
    Removed,
}

/// One tracked object as a tracker reports it for the current frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Identity, unique within a tracker's run, starting at 1.
    pub id: u64,
    /// The box reported for this frame.
    pub bbox: BBox,
    /// Score of the last matched detection.
    pub score: f64,
    /// Class of the last matched detection (-1 when unknown).
    pub class: i32,
    /// Life-cycle state.
    pub state: TrackState,
    /// Frames since the track was born.
    pub age: u32,
    /// Number of detections matched to the track.
    pub hits: u32,
    /// Frames since the last matched detection (0 when matched this frame).
    pub time_since_update: u32,
    /// Position, in the slice given to the tracker's `update`, of the detection that updated (or started)
    /// the track in this frame; `None` when the track coasted on its prediction, and for trackers that do
    /// not update tracks from a frame's detections (look-back). Not written to JSON Lines records (the
    /// numbering is the caller's own input).
    #[serde(skip)]
    pub det_index: Option<u32>,
}

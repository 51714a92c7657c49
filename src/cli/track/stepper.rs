//! The update of `kestrel track`'s frame loop (`--frames` / `--video`) for a tracker by detection: the
//! tracker's own `update`, or CenterTrack with `offset=flow`, whose offsets (c) come from the flow between
//! the previous frame and this one ([`FlowOffsets`], then `update_with_offsets`).

use kestrel::flow::{GrayImage, Pyramid, rgb_to_gray};
use kestrel::trackers::centertrack::{FlowOffsets, Offset};
use kestrel::trackers::{CenterTrack, Tracker, TrackerConfig};
use kestrel::types::Track;

/// Whether a tracker by detection needs the frames themselves: CenterTrack with `offset=flow`.
pub fn uses_frames(cfg: &TrackerConfig) -> bool {
    match cfg {
        TrackerConfig::CenterTrack(p) => p.offset == Offset::Flow,
        TrackerConfig::PerClass(c) => uses_frames(c),
        _ => false,
    }
}

/// One update of the frame loop's tracker by detection: the tracker's own `update`, or CenterTrack with
/// its offsets (c) from the flow between the previous frame and this one.
pub enum Stepper {
    /// The tracker's own update.
    Plain(Box<dyn Tracker + Send>),
    /// CenterTrack with offsets (c).
    Flow(Box<FlowStep>),
}

/// CenterTrack fed with [`FlowOffsets`] on consecutive frames.
pub struct FlowStep {
    tracker: CenterTrack,
    flow: FlowOffsets,
    gray: GrayImage,
    prev: Pyramid,
    cur: Pyramid,
    /// Whether `prev` holds the previous frame.
    has_prev: bool,
    offsets: Vec<[f32; 2]>,
}

impl Stepper {
    /// The stepper of `cfg`.
    pub fn new(cfg: &TrackerConfig) -> Stepper {
        match cfg {
            TrackerConfig::CenterTrack(p) if p.offset == Offset::Flow => {
                Stepper::Flow(Box::new(FlowStep {
                    tracker: CenterTrack::new(p.clone()),
                    flow: FlowOffsets::default(),
                    gray: GrayImage::default(),
                    prev: Pyramid::new(),
                    cur: Pyramid::new(),
                    has_prev: false,
                    offsets: Vec::new(),
                }))
            }
            _ => Stepper::Plain(cfg.build()),
        }
    }

    /// Tracks frame `img`'s detections `dets`.
    pub fn update(&mut self, img: &image::RgbImage, dets: &[kestrel::Detection]) -> &[Track] {
        match self {
            Stepper::Plain(t) => t.update(dets),
            Stepper::Flow(f) => {
                rgb_to_gray(img, &mut f.gray);
                f.cur.build(&f.gray, f.flow.lk.max_level);
                if f.has_prev {
                    f.flow.compute(&f.prev, &f.cur, dets, &mut f.offsets);
                } else {
                    // The first frame: no tracks to match, no motion to measure.
                    f.offsets.clear();
                    f.offsets.resize(dets.len(), [0.0, 0.0]);
                }
                std::mem::swap(&mut f.prev, &mut f.cur);
                f.has_prev = true;
                f.tracker.update_with_offsets(dets, &f.offsets)
            }
        }
    }
}

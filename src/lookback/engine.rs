//! The engine every mode runs on: the frame-step calls a run makes, each handed to the shared core
//! ([`super::core`]) and to the mode's own step ([`super::published`], [`super::plus`],
//! [`super::baselines`]).
//!
//! Per frame the pipeline calls, in this order:
//! 1. [`Engine::begin_frame`] — the motion step from the previous frame (optical flow on the pyramids the
//!    frame loop built once for this frame);
//! 2. [`Engine::apply_detections`] for every detector answer that became usable at this frame (answers
//!    for an older frame `j`: associated by IoU against the tracks' boxes *at frame j*, then marched);
//! 3. [`Engine::detector_frame`] when this frame was handed to the detector (the look-back modes snapshot
//!    their points there, so that the answer can be matched against them later), and
//!    [`Engine::offer_withdrawn`] when an earlier offer was replaced before the detector took it. Steps 2
//!    and 3 may come in either order: the real-time loop hands the frame over first, so the detector
//!    starts at once, and the tracks an answer then starts or re-locks are snapshotted as well;
//! 4. [`Engine::end_frame`] — keep-alive, the motion log, and the output of every finished frame.
//!
//! Once warm, a frame step of `lookback` and `lookback-plus` allocates only the `Vec<Track>` of the frame
//! it outputs (`tests/lookback_alloc.rs` counts it).

use super::baselines::{self, FlowFields, Frontier};
use super::core::{Arrival, AssocParams, Core};
use super::frames::PyramidHistory;
use super::mode::Mode;
use super::params::LookbackParams;
use super::plus::{self, Camera, Pace};
use super::published;
use super::track::Phase;
use crate::flow::Pyramid;
use crate::types::{Detection, Track};

/// What only one mode keeps.
enum ModeState {
    Lookback,
    /// The detector's pace, for keep-alive in answers, and the camera's motion (for the velocity tests
    /// relative to it).
    LookbackPlus(Pace, Box<Camera>),
    MotionOff,
    RoiEveryFrame,
    /// The point pairs of recent frames.
    FullFrameFlow(FlowFields),
    EveryFrame,
    /// The frames and answers the delayed output waits for.
    InterpDelayed(Frontier),
}

impl ModeState {
    fn new(mode: Mode) -> Self {
        match mode {
            Mode::Lookback => ModeState::Lookback,
            Mode::LookbackPlus => ModeState::LookbackPlus(Pace::default(), Box::default()),
            Mode::MotionOff => ModeState::MotionOff,
            Mode::RoiEveryFrame => ModeState::RoiEveryFrame,
            Mode::FullFrameFlow => ModeState::FullFrameFlow(FlowFields::default()),
            Mode::EveryFrame => ModeState::EveryFrame,
            Mode::InterpDelayed => ModeState::InterpDelayed(Frontier::default()),
        }
    }

    fn mode(&self) -> Mode {
        match self {
            ModeState::Lookback => Mode::Lookback,
            ModeState::LookbackPlus(..) => Mode::LookbackPlus,
            ModeState::MotionOff => Mode::MotionOff,
            ModeState::RoiEveryFrame => Mode::RoiEveryFrame,
            ModeState::FullFrameFlow(_) => Mode::FullFrameFlow,
            ModeState::EveryFrame => Mode::EveryFrame,
            ModeState::InterpDelayed(_) => Mode::InterpDelayed,
        }
    }
}

/// The tracker behind every look-back mode: tracks, association, keep-alive, motion log, output.
pub struct Engine {
    core: Core,
    state: ModeState,
}

impl Engine {
    /// An engine for `mode`; `frame_rate` is the source's frames per second (for the speed-adaptive ROI).
    pub fn new(mode: Mode, params: LookbackParams, frame_rate: f64) -> Self {
        Engine {
            core: Core::new(mode, params, frame_rate),
            state: ModeState::new(mode),
        }
    }

    /// Forgets every track and frame, as a new engine would, but keeps the buffers (a new sequence).
    pub fn reset(&mut self) {
        self.core.reset();
        if let ModeState::LookbackPlus(pace, cam) = &mut self.state {
            *pace = Pace::default();
            cam.clear();
        } else {
            self.state = ModeState::new(self.mode());
        }
    }

    /// The mode this engine runs.
    pub fn mode(&self) -> Mode {
        self.state.mode()
    }

    /// The live tracks as output rows (boxes at the engine's current frame).
    pub fn tracks(&self) -> Vec<Track> {
        self.core.output()
    }

    /// `(id, phase)` of every live track.
    pub fn phases(&self) -> Vec<(u64, Phase)> {
        self.core.tracks.iter().map(|t| (t.id, t.phase)).collect()
    }

    /// The largest motion of any track since frame `j`, as a fraction of the shorter side of its box (0
    /// without tracks): how far the flow has carried the boxes since the detector last looked, which is
    /// what adaptive key frames ([`super::clock::KeyFrames`]) watch. A track born after `j` counts from
    /// birth.
    pub fn drift_since(&self, j: usize) -> f64 {
        self.core.drift_since(j)
    }

    /// Step 1: motion from the previous frame to frame `k`.
    pub fn begin_frame(&mut self, k: usize, hist: &dyn PyramidHistory) {
        if let ModeState::InterpDelayed(f) = &mut self.state {
            f.newest = Some(k);
            return; // the frontier moves in `end_frame`
        }
        let prev = self.core.now;
        self.core.now = Some(k);
        let (Some(prev), Some(next)) = (prev.and_then(|p| hist.get(p)), hist.get(k)) else {
            return;
        };
        self.motion_step(prev, next, k);
    }

    fn motion_step(&mut self, prev: &Pyramid, next: &Pyramid, k: usize) {
        let (mut ctx, tracks) = self.core.split();
        match &mut self.state {
            ModeState::Lookback => published::step(&mut ctx, tracks, prev, next),
            ModeState::LookbackPlus(_, cam) => plus::step(&mut ctx, cam, tracks, prev, next),
            ModeState::RoiEveryFrame | ModeState::InterpDelayed(_) => {
                baselines::roi_step(&mut ctx, tracks, prev, next)
            }
            ModeState::FullFrameFlow(fields) => {
                baselines::full_frame_step(&mut ctx, tracks, fields, prev, next, k)
            }
            ModeState::MotionOff | ModeState::EveryFrame => {}
        }
    }

    /// Step 3: frame `k` was handed to the detector.
    pub fn detector_frame(&mut self, k: usize) {
        self.core.offer(k);
        match &mut self.state {
            ModeState::Lookback => self.core.snapshot_tracks(k, false),
            ModeState::LookbackPlus(..) => self.core.snapshot_tracks(k, true),
            ModeState::InterpDelayed(f) => f.sent.push_back(k),
            _ => {}
        }
    }

    /// Step 3b: frame `k`, handed to the detector earlier, was replaced by a newer frame before the
    /// detector took it (its mailbox holds one frame), so no answer for it will come: its snapshots are
    /// dropped, leaving room for the frames whose answers will.
    pub fn offer_withdrawn(&mut self, k: usize) {
        self.core.withdraw(k);
    }

    /// Step 2: the detector's answer for frame `j` became usable now.
    pub fn apply_detections(&mut self, j: usize, dets: &[Detection], hist: &dyn PyramidHistory) {
        if let ModeState::InterpDelayed(f) = &mut self.state {
            f.answer(j, dets);
            return;
        }
        self.associate_and_update(j, dets, hist);
    }

    /// IoU association of an answer for frame `j` with the tracks' boxes at `j`, then the mode's update
    /// of matched tracks and births of new ones.
    fn associate_and_update(&mut self, j: usize, dets: &[Detection], hist: &dyn PyramidHistory) {
        let t_now = self.core.now.unwrap_or(j);
        let at = Arrival { j, t: t_now, hist };
        let mut first_answer = false;
        if let ModeState::LookbackPlus(pace, _) = &mut self.state {
            first_answer = pace.first();
            pace.answer(j, t_now);
        }
        // The baselines associate as published, by IoU alone; lookback-plus in ByteTrack's two stages,
        // with its birth score and confirmation.
        let look_back = matches!(
            self.state,
            ModeState::Lookback | ModeState::LookbackPlus(..)
        );
        let plus = matches!(self.state, ModeState::LookbackPlus(..));
        let p = &self.core.p;
        let (assoc, birth_score, confirm, confirm_score) = if plus {
            let pp = &p.plus;
            let assoc = AssocParams {
                centre: p.centre_association || pp.centre_association,
                high: pp.high_score,
                second_iou: pp.second_iou,
            };
            let birth = pp.birth_score.max(pp.high_score);
            (assoc, birth, pp.confirm, pp.confirm_score)
        } else {
            let assoc = AssocParams {
                centre: look_back && p.centre_association,
                high: 0.0,
                second_iou: 0.0,
            };
            (assoc, f64::NEG_INFINITY, false, 0.0)
        };
        self.core.associate(j, dets, assoc);
        let pairs = std::mem::take(&mut self.core.s.pairs);
        for &(ti, di) in &pairs {
            let det = &dets[di];
            self.update_matched(ti, det, at);
            self.core.matched(ti, det, t_now);
        }
        self.core.s.pairs = pairs;
        if confirm {
            let s = &mut self.core.s;
            s.trk_matched.clear();
            s.trk_matched.resize(self.core.tracks.len(), false);
            for &(ti, _) in &s.pairs {
                s.trk_matched[ti] = true;
            }
            self.core.drop_unconfirmed();
        }
        let used = std::mem::take(&mut self.core.s.det_used);
        for (det, _) in dets.iter().zip(&used).filter(|(_, used)| !**used) {
            if det.score < birth_score {
                continue;
            }
            self.birth(det, at);
            // ByteTrack's first frame: the first answer's tracks are confirmed at once.
            if confirm && !first_answer && det.score < confirm_score {
                if let Some(tr) = self.core.tracks.last_mut() {
                    tr.confirmed = false;
                }
            }
        }
        self.core.s.det_used = used;
        // The answer came in the frame just handed to the detector (real time: the offer goes out
        // before the answers are polled, so the detector starts at once). The tracks it re-locked or
        // started hold points of this frame that the snapshot missed; without one, the next answer
        // could not select against its fresh box.
        if look_back && self.core.offers.back() == Some(&t_now) {
            let all = matches!(self.state, ModeState::LookbackPlus(..));
            self.core.snapshot_tracks(t_now, all);
        }
    }

    /// The mode's update of track `ti`, matched with `det` (an answer for frame `at.j` applied at `at.t`).
    fn update_matched(&mut self, ti: usize, det: &Detection, at: Arrival<'_>) {
        let (mut ctx, tracks) = self.core.split();
        let bbox = match &self.state {
            ModeState::Lookback => {
                return published::matched(&mut ctx, &mut tracks[ti], det.bbox, at);
            }
            ModeState::LookbackPlus(_, cam) => {
                return plus::matched(&mut ctx, cam, tracks, ti, det.bbox, at);
            }
            ModeState::MotionOff | ModeState::EveryFrame | ModeState::InterpDelayed(_) => det.bbox,
            ModeState::RoiEveryFrame => baselines::march_through_cache(&mut ctx, det.bbox, at),
            ModeState::FullFrameFlow(fields) => {
                baselines::march_fields(fields, det.bbox, at.j, at.t)
            }
        };
        let tr = &mut tracks[ti];
        tr.bbox = bbox;
        tr.phase = Phase::Tracking;
    }

    /// A new track for an unmatched detection of frame `at.j`, applied at frame `at.t`.
    fn birth(&mut self, det: &Detection, at: Arrival<'_>) {
        let mut tr = self.core.new_track(det, at.t);
        let (mut ctx, _) = self.core.split();
        match &self.state {
            ModeState::Lookback => published::birth(&mut ctx, &mut tr, det.bbox, at),
            ModeState::LookbackPlus(_, cam) => plus::birth(&mut ctx, cam, &mut tr, det.bbox, at),
            ModeState::MotionOff | ModeState::EveryFrame | ModeState::InterpDelayed(_) => {
                tr.phase = Phase::Tracking
            }
            ModeState::RoiEveryFrame => {
                tr.bbox = baselines::march_through_cache(&mut ctx, det.bbox, at);
                tr.phase = Phase::Tracking;
            }
            ModeState::FullFrameFlow(fields) => {
                tr.bbox = baselines::march_fields(fields, det.bbox, at.j, at.t);
                tr.phase = Phase::Tracking;
            }
        }
        self.core.tracks.push(tr);
    }

    /// Step 4: keep-alive, motion log, and the output of every frame that is ready.
    pub fn end_frame(
        &mut self,
        k: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        if matches!(self.state, ModeState::InterpDelayed(_)) {
            self.advance_frontier(k, hist, out);
            return;
        }
        self.finish_frame(k);
        out.push((k, self.core.output()));
    }

    fn finish_frame(&mut self, k: usize) {
        let (keep, lost) = match &self.state {
            ModeState::LookbackPlus(pace, _) => (pace.keep(&self.core.p), pace.lost(&self.core.p)),
            _ => (self.core.p.keep_alive as usize, 0),
        };
        self.core.finish_frame(k, keep, lost);
    }

    /// `interp-delayed`: emits every frame up to `k` whose detector answer (the last detector frame at or
    /// before it) is in, carrying the boxes forward with ROI flow through the cached pyramids.
    fn advance_frontier(
        &mut self,
        k: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        loop {
            let f = self.core.now.map_or(0, |n| n + 1);
            let ready = match &self.state {
                ModeState::InterpDelayed(frontier) => frontier.ready(f),
                _ => true,
            };
            if f > k || !ready {
                return;
            }
            self.frontier_step(f, hist, out);
        }
    }

    fn frontier_step(
        &mut self,
        f: usize,
        hist: &dyn PyramidHistory,
        out: &mut Vec<(usize, Vec<Track>)>,
    ) {
        let prev = self.core.now;
        self.core.now = Some(f);
        if let (Some(a), Some(b)) = (prev.and_then(|p| hist.get(p)), hist.get(f)) {
            self.motion_step(a, b, f);
        }
        while let ModeState::InterpDelayed(frontier) = &mut self.state {
            if frontier.arrived.front().is_none_or(|(j, _)| *j > f) {
                break;
            }
            let (j, dets) = frontier.arrived.pop_front().expect("checked");
            self.associate_and_update(j, &dets, hist);
        }
        self.finish_frame(f);
        out.push((f, self.core.output()));
    }

    /// End of the sequence: emits whatever is still waiting (`interp-delayed` frames whose answer never
    /// came are carried on motion alone).
    pub fn finish(&mut self, hist: &dyn PyramidHistory, out: &mut Vec<(usize, Vec<Track>)>) {
        let ModeState::InterpDelayed(frontier) = &mut self.state else {
            return;
        };
        frontier.sent.clear();
        if let Some(k) = frontier.newest {
            self.advance_frontier(k, hist, out);
        }
    }

    /// Whether frames are waiting for a detector answer before they can be output.
    pub fn waiting(&self) -> bool {
        matches!(&self.state, ModeState::InterpDelayed(f) if !f.sent.is_empty())
    }
}

//! The track store of the ByteTrack family (ByteTrack, and BoT-SORT and kestrel's `best`, which build on it):
//! the original's track lists (`tracked_stracks`, `lost_stracks`, `removed_stracks`) and their bookkeeping
//! (`joint_stracks`, `sub_stracks`, `remove_duplicate_stracks`) over one arena of tracks.
//!
//! **How the tracks are stored.** The originals keep track objects in Python lists and move references
//! between them, testing membership by track id. Here every track lives in one arena (`Vec<STrack<K>>`), the
//! lists hold arena indices, and a deleted track's slot goes on a free list for the next new track, so that a
//! frame moves indices, not tracks, and allocates nothing once the arena has reached the largest number of
//! tracks held at once (a new track reuses the slot's payload `K` in place, buffers included). Membership
//! tests use stamps instead of sets: each list operation takes a fresh number from a counter, marks the
//! tracks of one list with it, and a track is "in" that list when its mark equals the stamp. The removed
//! list, which the originals let grow for the whole run and read only to filter the lost list, is a flag.
//!
//! `K` is what a tracker keeps per track besides the bookkeeping: its Kalman state (and, for BoT-SORT, its
//! appearance feature); [`TrackBox`] gives the box the duplicate test compares.

use super::{IdCounter, Matcher};
use crate::geometry::{BBox, PixelConvention};

/// Tracked/lost pairs closer than this IoU distance are duplicates; the younger one is dropped.
const DUPLICATE_DIST: f64 = 0.15;

/// The box of a track's state (`STrack.tlbr`).
pub(crate) trait TrackBox {
    /// `[x1, y1, x2, y2]` of the state, computed as the original's `tlbr` (`tlwh` then `x + w`).
    fn tlbr(&self) -> BBox;
}

/// A track's life-cycle state (the original's `TrackState`, without `New`, which no stored track has).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) enum State {
    Tracked,
    Lost,
    Removed,
}

/// One track: the original's `STrack` bookkeeping around the tracker's payload `K`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct STrack<K> {
    pub id: u64,
    pub kf: K,
    pub state: State,
    pub is_activated: bool,
    pub score: f64,
    pub class: i32,
    /// Frame of the last match (`end_frame`).
    pub frame_id: u32,
    pub start_frame: u32,
    pub hits: u32,
    in_removed: bool,
    alive: bool,
    mark: u64,
}

/// The lists one frame's association changes (the locals of the original's `update`).
#[derive(Debug, Clone, Default)]
pub(crate) struct Changes {
    pub activated: Vec<usize>,
    pub refind: Vec<usize>,
    pub lost_new: Vec<usize>,
    pub removed_new: Vec<usize>,
}

impl Changes {
    pub fn clear(&mut self) {
        self.activated.clear();
        self.refind.clear();
        self.lost_new.clear();
        self.removed_new.clear();
    }
}

/// The tracks, the two lists that hold them, and the frame and identity counters.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Tracks<K> {
    pub frame_id: u32,
    ids: IdCounter,
    pub arena: Vec<STrack<K>>,
    free: Vec<usize>,
    stamp: u64,
    /// `tracked_stracks`: tracked tracks, confirmed or not.
    pub tracked: Vec<usize>,
    /// `lost_stracks`.
    pub lost: Vec<usize>,
    // Buffers of the duplicate test.
    #[serde(skip)]
    matcher: Matcher,
    #[serde(skip)]
    boxes_a: Vec<BBox>,
    #[serde(skip)]
    boxes_b: Vec<BBox>,
    #[serde(skip)]
    dup_a: Vec<bool>,
    #[serde(skip)]
    dup_b: Vec<bool>,
}

impl<K: Default + TrackBox> Tracks<K> {
    fn next_stamp(&mut self) -> u64 {
        self.stamp += 1;
        self.stamp
    }

    /// `STrack.activate`: a new tracked track with the next id, in a free slot whose payload `init` sets
    /// (it gets the slot's previous payload, to reuse its buffers). Only tracks born on the tracker's first
    /// frame are confirmed at once.
    pub fn start(&mut self, score: f64, class: i32, init: impl FnOnce(&mut K)) -> usize {
        let slot = match self.free.pop() {
            Some(slot) => slot,
            None => {
                self.arena.push(STrack {
                    id: 0,
                    kf: K::default(),
                    state: State::Tracked,
                    is_activated: false,
                    score: 0.0,
                    class: 0,
                    frame_id: 0,
                    start_frame: 0,
                    hits: 0,
                    in_removed: false,
                    alive: false,
                    mark: 0,
                });
                self.arena.len() - 1
            }
        };
        let frame_id = self.frame_id;
        let id = self.ids.next_id();
        let t = &mut self.arena[slot];
        init(&mut t.kf);
        t.id = id;
        t.state = State::Tracked;
        t.is_activated = frame_id == 1;
        t.score = score;
        t.class = class;
        t.frame_id = frame_id;
        t.start_frame = frame_id;
        t.hits = 1;
        t.in_removed = false;
        t.alive = true;
        t.mark = 0;
        slot
    }

    /// The bookkeeping of `STrack.update` / `STrack.re_activate` (the caller updates the payload).
    pub fn matched(&mut self, idx: usize, score: f64, class: i32) {
        let frame_id = self.frame_id;
        let t = &mut self.arena[idx];
        t.frame_id = frame_id;
        t.state = State::Tracked;
        t.is_activated = true;
        t.score = score;
        t.class = class;
        t.hits += 1;
    }

    /// Step 2's lists: `pool` = the activated tracked tracks, then the lost ones (`joint_stracks(tracked,
    /// lost)`: the two lists never share a track, so it is their concatenation); `unconfirmed` = the tracked
    /// tracks not activated yet (one detection so far), which wait for the last association. Both are
    /// cleared first.
    pub fn split_pool(&self, pool: &mut Vec<usize>, unconfirmed: &mut Vec<usize>) {
        pool.clear();
        unconfirmed.clear();
        for &i in &self.tracked {
            if self.arena[i].is_activated {
                pool.push(i);
            } else {
                unconfirmed.push(i);
            }
        }
        pool.extend_from_slice(&self.lost);
    }

    /// Step 5: lost tracks unmatched for more than `max_time_lost` frames are removed.
    pub fn remove_expired(&mut self, max_time_lost: u32, changes: &mut Changes) {
        for &i in &self.lost {
            let t = &mut self.arena[i];
            if self.frame_id - t.frame_id > max_time_lost {
                t.state = State::Removed;
                changes.removed_new.push(i);
            }
        }
    }

    /// The end-of-frame list bookkeeping, in the original's order: tracked = the still-tracked ones +
    /// activated + refound (no duplicates); lost = lost − tracked + newly lost, then − removed (the removed
    /// list as it was before this frame's removals join it); then the tracked/lost duplicates; tracks in
    /// neither list are freed. (A lost track removed for age so stays in the lost list one more frame, where
    /// it can still be found again, as in the originals.)
    pub fn update_lists(&mut self, f: &Changes) {
        let arena = &mut self.arena;
        self.tracked.retain(|&i| arena[i].state == State::Tracked);
        let s = self.next_stamp();
        joint_into(&mut self.arena, s, &mut self.tracked, &f.activated);
        joint_into(&mut self.arena, s, &mut self.tracked, &f.refind);
        let arena = &self.arena;
        self.lost.retain(|&i| arena[i].mark != s);
        self.lost.extend_from_slice(&f.lost_new);
        self.lost.retain(|&i| !arena[i].in_removed);
        for &i in &f.removed_new {
            self.arena[i].in_removed = true;
        }
        self.remove_duplicates();
        let s = self.next_stamp();
        for &i in self.tracked.iter().chain(&self.lost) {
            self.arena[i].mark = s;
        }
        for (slot, t) in self.arena.iter_mut().enumerate() {
            if t.alive && t.mark != s {
                t.alive = false;
                self.free.push(slot);
            }
        }
    }

    /// `remove_duplicate_stracks(tracked, lost)`: of a tracked and a lost track overlapping with IoU
    /// distance < 0.15 (inclusive pixels), the one tracked for fewer frames is dropped (the tracked one on
    /// ties, as the original's `timep > timeq` test decides).
    fn remove_duplicates(&mut self) {
        let (na, nb) = (self.tracked.len(), self.lost.len());
        if na == 0 || nb == 0 {
            return;
        }
        self.boxes_a.clear();
        self.boxes_a
            .extend(self.tracked.iter().map(|&i| self.arena[i].kf.tlbr()));
        self.boxes_b.clear();
        self.boxes_b
            .extend(self.lost.iter().map(|&i| self.arena[i].kf.tlbr()));
        self.matcher.iou_cost(
            &self.boxes_a,
            &self.boxes_b,
            PixelConvention::Inclusive,
            None,
        );
        self.dup_a.clear();
        self.dup_a.resize(na, false);
        self.dup_b.clear();
        self.dup_b.resize(nb, false);
        for p in 0..na {
            let row = self.matcher.cost.row(p);
            for (q, &dist) in row.iter().enumerate() {
                if dist < DUPLICATE_DIST {
                    let tp = &self.arena[self.tracked[p]];
                    let tq = &self.arena[self.lost[q]];
                    let timep = tp.frame_id as i64 - tp.start_frame as i64;
                    let timeq = tq.frame_id as i64 - tq.start_frame as i64;
                    if timep > timeq {
                        self.dup_b[q] = true;
                    } else {
                        self.dup_a[p] = true;
                    }
                }
            }
        }
        let mut dup = self.dup_a.iter();
        self.tracked.retain(|_| !dup.next().is_some_and(|&d| d));
        let mut dup = self.dup_b.iter();
        self.lost.retain(|_| !dup.next().is_some_and(|&d| d));
    }

    /// Forgets every track and restarts the counters.
    pub fn reset(&mut self) {
        self.frame_id = 0;
        self.ids.reset();
        self.arena.clear();
        self.free.clear();
        self.tracked.clear();
        self.lost.clear();
    }

    /// Number of tracks held (tracked, unconfirmed and lost).
    pub fn live(&self) -> usize {
        self.tracked.len() + self.lost.len()
    }
}

/// `joint_stracks(a, b)` into `a`: appends the tracks of `b` not already in `a` (membership by `stamp`).
fn joint_into<K>(arena: &mut [STrack<K>], stamp: u64, a: &mut Vec<usize>, b: &[usize]) {
    for &i in a.iter() {
        arena[i].mark = stamp;
    }
    for &i in b {
        if arena[i].mark != stamp {
            arena[i].mark = stamp;
            a.push(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, Default)]
    struct Fixed(BBox);

    impl TrackBox for Fixed {
        fn tlbr(&self) -> BBox {
            self.0
        }
    }

    /// A tracked track overlapping a lost one (IoU distance < 0.15) is dropped when it is the younger; the
    /// freed slot is reused by the next new track, payload included.
    #[test]
    fn duplicates_and_slot_reuse() {
        let mut t: Tracks<Fixed> = Tracks {
            frame_id: 1,
            ..Default::default()
        };
        let b = BBox::from_tlwh(0.0, 0.0, 50.0, 100.0);
        let old = t.start(0.9, 0, |k| k.0 = b);
        let mut ch = Changes::default();
        ch.activated.push(old);
        t.update_lists(&ch);
        // Frames 2..4: the old track is matched, so it has been tracked for 3 frames, then lost.
        for f in 2..=4 {
            t.frame_id = f;
            t.matched(old, 0.9, 0);
        }
        t.frame_id = 5;
        t.arena[old].state = State::Lost;
        ch.clear();
        ch.lost_new.push(old);
        let young = t.start(0.9, 0, |k| k.0 = b.translated(1.0, 0.0));
        ch.activated.push(young);
        t.update_lists(&ch);
        assert_eq!(
            (t.tracked.as_slice(), t.lost.as_slice()),
            ([].as_slice(), [old].as_slice())
        );
        assert_eq!(t.live(), 1);
        // The young track's slot was freed and is reused, with its previous payload handed to `init`.
        let mut seen = None;
        let again = t.start(0.5, 0, |k| seen = Some(k.0));
        assert_eq!((again, seen), (young, Some(b.translated(1.0, 0.0))));
        assert_eq!(t.arena[again].id, 3);
        assert!(!t.arena[again].is_activated, "born after the first frame");
    }
}

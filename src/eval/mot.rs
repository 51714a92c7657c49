//! MOTChallenge 2D box evaluation: reading a sequence and TrackEval's `MotChallenge2DBox` preprocessing.
//!
//! The rules, in TrackEval's order:
//! 1. Every frame of the ground truth and of the results must be within `1..=seqLength`.
//! 2. No id may appear twice in one frame (checked for every frame, results first, before anything else).
//! 3. Tracker rows must have class (column 8) at most 1 (`-1` or `1`).
//! 4. For MOT16/17/20 (not MOT15): in each frame the tracker boxes are matched to *all* ground-truth boxes of
//!    the frame with the Hungarian algorithm on IoU (pairs below IoU 0.5 cannot match); a tracker box matched
//!    to a distractor (classes 2, 7, 8, 12, and 6 for MOT20) is removed. Ground-truth classes must be 1..13.
//! 5. Only ground truth with a non-zero flag (column 7, as an integer) and, except for MOT15, class 1 is kept.
//!
//! Errors name the file and line when the rows came from files ([`evaluate_mot_files`]); for rows passed
//! in memory ([`evaluate_mot_sequence`]) the location is `<ground truth>` / `<tracker>` and the 1-based
//! index of the row in its slice.

// Index loops mirror the numpy code they reproduce, which keeps its order of operations visible.
#![allow(clippy::needless_range_loop)]

use super::lsap::Lsap;
use super::{Benchmark, EPS, EvalSeq, MetricSet, MotMetrics, box_area, iou_with_areas};
use crate::error::{Error, Location, Result};
use crate::io::mot::MotRow;
use std::path::{Path, PathBuf};

/// One sequence's ground truth and tracker rows, in memory.
#[derive(Debug, Clone, Copy)]
pub struct SequenceInput<'a> {
    /// Ground-truth rows (`gt.txt`), in file order.
    pub gt: &'a [MotRow],
    /// Tracker rows, in file order.
    pub tracker: &'a [MotRow],
    /// `seqLength` of the sequence (`seqinfo.ini`): valid frames are `1..=seq_length`.
    pub seq_length: u32,
}

/// Where the rows of a sequence came from, to name file and line in errors.
#[derive(Debug, Clone)]
pub struct MotFiles {
    /// Sequence name (as TrackEval names it in messages).
    pub name: String,
    /// The ground-truth file.
    pub gt: PathBuf,
    /// The tracker results file.
    pub tracker: PathBuf,
}

/// Evaluates one sequence with HOTA, CLEAR, Identity and Count.
pub fn evaluate_mot_sequence(seq: &SequenceInput, benchmark: Benchmark) -> Result<MotMetrics> {
    evaluate_mot_sequence_with(seq, benchmark, MetricSet::default(), None)
}

/// Evaluates one sequence with the chosen metrics; `files` (when the rows came from files) lets errors
/// name the file and line.
pub fn evaluate_mot_sequence_with(
    seq: &SequenceInput,
    benchmark: Benchmark,
    metrics: MetricSet,
    files: Option<&MotFiles>,
) -> Result<MotMetrics> {
    let data = preprocess(seq, benchmark, files)?;
    Ok(data.evaluate(metrics))
}

/// Reads `gt` and `tracker` (MOTChallenge rows) and evaluates them as one sequence of `seq_length` frames.
pub fn evaluate_mot_files(
    files: &MotFiles,
    seq_length: u32,
    benchmark: Benchmark,
    metrics: MetricSet,
) -> Result<MotMetrics> {
    let gt = crate::io::mot::read_rows(&files.gt)?;
    let tracker = crate::io::mot::read_rows(&files.tracker)?;
    evaluate_mot_sequence_with(
        &SequenceInput {
            gt: &gt,
            tracker: &tracker,
            seq_length,
        },
        benchmark,
        metrics,
        Some(files),
    )
}

/// Which input a row index refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Side {
    Gt,
    Tracker,
}

/// The location of row `row` (0-based index into the rows of `side`).
pub(crate) fn row_location(side: Side, row: usize, files: Option<(&Path, &Path)>) -> Location {
    match files {
        Some((gt, tr)) => {
            let path = if side == Side::Gt { gt } else { tr };
            match line_of_row(path, row) {
                Some(line) => Location::line(path, line),
                None => Location::file(path),
            }
        }
        None => {
            let name = if side == Side::Gt {
                "<ground truth>"
            } else {
                "<tracker>"
            };
            Location::line(name, row + 1)
        }
    }
}

/// The 1-based line of the `row`-th row of a text file whose readers skip blank lines (only spaces and
/// tabs). Only called when reporting an error, so re-reading the file is fine.
pub(crate) fn line_of_row(path: &Path, row: usize) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    text.split('\n')
        .enumerate()
        .filter(|(_, l)| {
            !l.strip_suffix('\r')
                .unwrap_or(l)
                .bytes()
                .all(|b| b == b' ' || b == b'\t')
        })
        .nth(row)
        .map(|(i, _)| i + 1)
}

/// Rows of one side grouped by frame (a stable counting sort: file order kept within a frame).
pub(crate) struct ByFrame {
    /// Row indices, frame after frame.
    pub order: Vec<u32>,
    /// `order[start[t]..start[t + 1]]` are the rows of timestep `t`.
    pub start: Vec<usize>,
}

impl ByFrame {
    /// Groups rows with 0-based timesteps `ts(row)`, all `< n`.
    pub(crate) fn new(len: usize, n: usize, ts: impl Fn(usize) -> usize) -> ByFrame {
        let mut start = vec![0usize; n + 1];
        for i in 0..len {
            start[ts(i) + 1] += 1;
        }
        for t in 0..n {
            start[t + 1] += start[t];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; len];
        for i in 0..len {
            let t = ts(i);
            order[fill[t]] = i as u32;
            fill[t] += 1;
        }
        ByFrame { order, start }
    }

    #[inline]
    pub(crate) fn rows(&self, t: usize) -> &[u32] {
        &self.order[self.start[t]..self.start[t + 1]]
    }
}

/// Finds an id used twice in one frame: returns the row index of its second occurrence.
pub(crate) fn duplicate_in_frame(
    rows: &[u32],
    id: impl Fn(usize) -> i64,
    buf: &mut Vec<(i64, u32)>,
) -> Option<(i64, usize)> {
    buf.clear();
    buf.extend(rows.iter().map(|&r| (id(r as usize), r)));
    buf.sort_unstable();
    buf.windows(2)
        .find(|w| w[0].0 == w[1].0)
        .map(|w| (w[0].0, w[1].1 as usize))
}

fn invalid_frames_error(
    side: Side,
    rows: &[MotRow],
    seq_length: u32,
    seq_name: &str,
    files: Option<(&Path, &Path)>,
) -> Result<()> {
    let bad: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i].frame < 1 || rows[i].frame > seq_length)
        .collect();
    if bad.is_empty() {
        return Ok(());
    }
    let mut frames: Vec<u32> = bad.iter().map(|&i| rows[i].frame).collect();
    frames.sort_unstable();
    frames.dedup();
    let shown: Vec<String> = frames.iter().take(10).map(|f| f.to_string()).collect();
    let more = if frames.len() > 10 {
        format!(" and {} more", frames.len() - 10)
    } else {
        String::new()
    };
    let text = if side == Side::Gt {
        "Ground-truth"
    } else {
        "Tracking"
    };
    Err(Error::invalid(
        row_location(side, bad[0], files),
        format!(
            "{text} data contains the following invalid timesteps in seq {seq_name}: {}{more} \
             (frames must be 1..={seq_length}, the seqLength of seqinfo.ini)",
            shown.join(", ")
        ),
    ))
}

/// TrackEval's `MotChallenge2DBox.get_raw_seq_data` + `get_preprocessed_seq_data` for one sequence.
pub fn preprocess(
    seq: &SequenceInput,
    benchmark: Benchmark,
    files: Option<&MotFiles>,
) -> Result<EvalSeq> {
    let paths = files.map(|f| (f.gt.as_path(), f.tracker.as_path()));
    let seq_name = files.map_or("<sequence>", |f| f.name.as_str());
    let (gt, tr) = (seq.gt, seq.tracker);
    // TrackEval loads the ground truth first.
    invalid_frames_error(Side::Gt, gt, seq.seq_length, seq_name, paths)?;
    invalid_frames_error(Side::Tracker, tr, seq.seq_length, seq_name, paths)?;
    let n = seq.seq_length as usize;
    let gt_by = ByFrame::new(gt.len(), n, |i| gt[i].frame as usize - 1);
    let tr_by = ByFrame::new(tr.len(), n, |i| tr[i].frame as usize - 1);

    // Unique ids per frame, all frames before any preprocessing (tracker first within a frame).
    let mut buf = Vec::new();
    for t in 0..n {
        if let Some((id, row)) = duplicate_in_frame(tr_by.rows(t), |r| tr[r].id, &mut buf) {
            return Err(Error::invalid(
                row_location(Side::Tracker, row, paths),
                format!(
                    "Tracker predicts the same ID more than once in a single timestep (seq: {seq_name}, frame: {}, ids: {id})",
                    t + 1
                ),
            ));
        }
        if let Some((id, row)) = duplicate_in_frame(gt_by.rows(t), |r| gt[r].id, &mut buf) {
            return Err(Error::invalid(
                row_location(Side::Gt, row, paths),
                format!(
                    "Ground-truth has the same ID more than once in a single timestep (seq: {seq_name}, frame: {}, ids: {id})",
                    t + 1
                ),
            ));
        }
    }

    let preproc = benchmark != Benchmark::Mot15;
    let distractor =
        |c: i32| matches!(c, 2 | 7 | 8 | 12) || (benchmark == Benchmark::Mot20 && c == 6);
    let mut out = EvalSeq::builder(n);
    let mut lsap = Lsap::new();
    let mut sim = Vec::new();
    let mut tboxes: Vec<crate::BBox> = Vec::new();
    let mut tareas: Vec<f64> = Vec::new();
    let mut cost = Vec::new();
    let mut kept: Vec<f64> = Vec::new();
    let mut remove = Vec::new();
    let mut keep_gt = Vec::new();
    let mut keep_tr = Vec::new();
    let mut gt_ids = Vec::new();
    let mut tr_ids = Vec::new();
    for t in 0..n {
        let grows = gt_by.rows(t);
        let trows = tr_by.rows(t);
        // Tracker class must be <= 1 (TrackEval reports the largest).
        if let Some(&worst) = trows.iter().max_by_key(|&&r| tr[r as usize].class) {
            let class = tr[worst as usize].class;
            if class > 1 {
                return Err(Error::invalid(
                    row_location(Side::Tracker, worst as usize, paths),
                    format!(
                        "Evaluation is only valid for pedestrian class. Non pedestrian class ({class}) found in \
                         sequence {seq_name} at frame {} (column 8 of a result row must be -1 or 1)",
                        t + 1
                    ),
                ));
            }
        }
        let (ng, nt) = (grows.len(), trows.len());
        tboxes.clear();
        tboxes.extend(trows.iter().map(|&r| tr[r as usize].bbox));
        tareas.clear();
        tareas.extend(tboxes.iter().map(box_area));
        keep_gt.clear();
        keep_gt.extend(grows.iter().map(|&g| {
            let row = &gt[g as usize];
            let flagged = row.conf as i64 != 0;
            flagged && (!preproc || row.class == 1)
        }));
        // IoU rows are needed for the gt that is evaluated and for distractors (whether the matching is needed
        // at all); the others only when the matching runs. Rows not computed hold NaN until then.
        sim.clear();
        sim.resize(ng * nt, f64::NAN);
        let fill_row = |sim: &mut [f64], i: usize| {
            let gb = &gt[grows[i] as usize].bbox;
            let ga = box_area(gb);
            for ((s, b), &ta) in sim[i * nt..(i + 1) * nt]
                .iter_mut()
                .zip(&tboxes)
                .zip(&tareas)
            {
                *s = iou_with_areas(gb, b, ga, ta);
            }
        };
        for i in 0..ng {
            if keep_gt[i] || (preproc && distractor(gt[grows[i] as usize].class)) {
                fill_row(&mut sim, i);
            }
        }
        remove.clear();
        remove.resize(nt, false);
        if preproc && ng > 0 && nt > 0 {
            if let Some(&bad) = grows
                .iter()
                .find(|&&g| !(1..=13).contains(&gt[g as usize].class))
            {
                let class = gt[bad as usize].class;
                return Err(Error::invalid(
                    row_location(Side::Gt, bad as usize, paths),
                    format!(
                        "Attempting to evaluate using invalid gt classes ({class} in frame {}; {} ground truth classes \
                         are 1..13). Check the gt data, or evaluate it as MOT15 (no preprocessing)",
                        t + 1,
                        benchmark.name()
                    ),
                ));
            }
            // Only a distractor that some tracker box overlaps by IoU >= 0.5 can remove anything; without
            // one the matching cannot change the result and is skipped.
            let needed = grows.iter().enumerate().any(|(i, &g)| {
                distractor(gt[g as usize].class)
                    && sim[i * nt..(i + 1) * nt].iter().any(|&s| s >= 0.5 - EPS)
            });
            if needed {
                for i in 0..ng {
                    if !keep_gt[i] && !distractor(gt[grows[i] as usize].class) {
                        fill_row(&mut sim, i);
                    }
                }
                cost.clear();
                cost.extend(sim.iter().map(|&s| if s < 0.5 - EPS { -0.0 } else { -s }));
                let pairs = lsap
                    .solve_sparse(ng, nt, &cost)
                    .expect("IoU matrix is finite");
                for &(r, c) in pairs {
                    // matched if the (thresholded) score is above eps
                    if -cost[r * nt + c] > EPS && distractor(gt[grows[r] as usize].class) {
                        remove[c] = true;
                    }
                }
            }
        }
        keep_tr.clear();
        keep_tr.extend(remove.iter().map(|&r| !r));
        gt_ids.clear();
        gt_ids.extend(
            grows
                .iter()
                .zip(&keep_gt)
                .filter(|(_, k)| **k)
                .map(|(&g, _)| gt[g as usize].id),
        );
        tr_ids.clear();
        tr_ids.extend(
            trows
                .iter()
                .zip(&keep_tr)
                .filter(|(_, k)| **k)
                .map(|(&r, _)| tr[r as usize].id),
        );
        if keep_gt.iter().all(|&k| k) && keep_tr.iter().all(|&k| k) {
            out.push_frame(&gt_ids, &tr_ids, sim.iter().copied());
            continue;
        }
        // The kept rows of the kept columns, a row slice at a time when every column is kept (the usual
        // case: ground truth of other classes removed, no tracker box on a distractor).
        kept.clear();
        let every_tr = keep_tr.iter().all(|&k| k);
        for i in (0..ng).filter(|&i| keep_gt[i]) {
            let row = &sim[i * nt..(i + 1) * nt];
            if every_tr {
                kept.extend_from_slice(row);
            } else {
                kept.extend(
                    row.iter()
                        .zip(&keep_tr)
                        .filter(|(_, k)| **k)
                        .map(|(s, _)| *s),
                );
            }
        }
        out.push_frame(&gt_ids, &tr_ids, kept.iter().copied());
    }
    Ok(out.finish())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BBox;

    fn gt(frame: u32, id: i64, x: f64, class: i32, flag: f64) -> MotRow {
        let mut r = MotRow::result(frame, id, BBox::from_tlwh(x, 0.0, 10.0, 10.0), flag);
        r.class = class;
        r.visibility = 1.0;
        r
    }

    fn hyp(frame: u32, id: i64, x: f64) -> MotRow {
        MotRow::result(frame, id, BBox::from_tlwh(x, 0.0, 10.0, 10.0), 1.0)
    }

    /// MOT17 preprocessing of a one-frame sequence in memory.
    fn mot17(g: &[MotRow], h: &[MotRow]) -> Result<EvalSeq> {
        let seq = SequenceInput {
            gt: g,
            tracker: h,
            seq_length: 1,
        };
        preprocess(&seq, Benchmark::Mot17, None)
    }

    #[test]
    fn distractor_matches_are_removed() {
        // Frame 1: a pedestrian at 0 and a static person (class 7) at 100; tracker boxes on both and one
        // false positive at 300. The box on the static person goes, the false positive stays.
        let g = [gt(1, 1, 0.0, 1, 1.0), gt(1, 2, 100.0, 7, 1.0)];
        let h = [hyp(1, 5, 1.0), hyp(1, 6, 101.0), hyp(1, 7, 300.0)];
        let seq = SequenceInput {
            gt: &g,
            tracker: &h,
            seq_length: 1,
        };
        let d = preprocess(&seq, Benchmark::Mot17, None).unwrap();
        assert_eq!((d.num_gt_dets, d.num_tracker_dets), (1, 2));
        // MOT15: no preprocessing, both gt count (class ignored), all tracker boxes kept.
        let d = preprocess(&seq, Benchmark::Mot15, None).unwrap();
        assert_eq!((d.num_gt_dets, d.num_tracker_dets), (2, 3));
    }

    #[test]
    fn zero_flag_ground_truth_is_ignored_but_still_absorbs_matches() {
        let g = [gt(1, 1, 0.0, 1, 0.0)];
        let h = [hyp(1, 5, 0.0)];
        let d = mot17(&g, &h).unwrap();
        // Class 1 is not a distractor: the tracker box stays (a false positive), the gt is dropped.
        assert_eq!((d.num_gt_dets, d.num_tracker_dets), (0, 1));
    }

    #[test]
    fn errors() {
        let expect = |g: &[MotRow], h: &[MotRow], needle: &str| {
            let e = mot17(g, h).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        };
        let g = [gt(1, 1, 0.0, 1, 1.0)];
        expect(
            &g,
            &[hyp(1, 5, 0.0), hyp(2, 5, 0.0)],
            "<tracker>:2: Tracking data contains the following invalid timesteps",
        );
        expect(
            &g,
            &[hyp(1, 5, 0.0), hyp(1, 5, 50.0)],
            "<tracker>:2: Tracker predicts the same ID more than once",
        );
        let mut h = [hyp(1, 5, 0.0)];
        h[0].class = 2;
        expect(
            &g,
            &h,
            "<tracker>:1: Evaluation is only valid for pedestrian class",
        );
        expect(
            &[gt(1, 1, 0.0, 14, 1.0)],
            &[hyp(1, 5, 0.0)],
            "<ground truth>:1: Attempting to evaluate using invalid gt classes",
        );
    }
}

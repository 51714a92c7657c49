//! KITTI 2D box tracking evaluation with TrackEval 1.3.0's `Kitti2DBox` rules, for Car and Pedestrian.
//!
//! Reading (TrackEval's loader): frames are 0-based and must be `< seq_length` (the seqmap's last column);
//! ground-truth `DontCare` rows are ignore regions; rows with a negative id are dropped; class names map to
//! TrackEval's ids (`Car`, `Van`, `Truck`, `Pedestrian`, `Person` (sitting), `Cyclist`, `Tram`, `Misc`,
//! `DontCare`, case-insensitive) and any other name is an error.
//!
//! Preprocessing, per frame and class:
//! 1. Ground truth of the class and of its distractor (`Van` for Car, `Person` for Pedestrian) and tracker
//!    boxes of the class are kept for matching.
//! 2. Tracker boxes are matched to that ground truth with the Hungarian algorithm at IoU >= 0.5; a tracker
//!    box matched to a distractor, or to ground truth with occlusion > 2 or truncation > 0, is removed.
//! 3. An unmatched tracker box is removed if it is at most 25 px high or lies more than 50 % (of its own
//!    area) inside a `DontCare` region.
//! 4. Only ground truth of the class with occlusion <= 2 and truncation <= 0 is evaluated.
//!
//! After preprocessing no id may appear twice in one frame (TrackEval checks this only here for KITTI).

// Index loops mirror the numpy code they reproduce, which keeps its order of operations visible.
#![allow(clippy::needless_range_loop)]

use super::lsap::Lsap;
use super::mot::{ByFrame, MotFiles, Side, duplicate_in_frame, row_location};
use super::{EPS, EvalSeq, MetricSet, MotMetrics, box_ioa, box_iou};
use crate::error::{Error, Result};
use crate::geometry::BBox;
use crate::io::kitti::KittiRow;

/// The two classes TrackEval evaluates on KITTI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KittiClass {
    /// `Car` (distractor `Van`).
    Car,
    /// `Pedestrian` (distractor `Person`, i.e. person sitting).
    Pedestrian,
}

impl KittiClass {
    /// TrackEval's name, `car` / `pedestrian`.
    pub fn name(self) -> &'static str {
        match self {
            KittiClass::Car => "car",
            KittiClass::Pedestrian => "pedestrian",
        }
    }

    /// Parses `car` / `pedestrian` (case-insensitive).
    pub fn parse(s: &str) -> Option<KittiClass> {
        match s.to_ascii_lowercase().as_str() {
            "car" => Some(KittiClass::Car),
            "pedestrian" => Some(KittiClass::Pedestrian),
            _ => None,
        }
    }

    /// Parses a comma-separated list (`car,pedestrian`); an unknown or repeated class is an error.
    ///
    /// ```
    /// use kestrel::eval::kitti::KittiClass;
    /// assert_eq!(KittiClass::parse_list(" pedestrian,car ").unwrap(), [KittiClass::Pedestrian, KittiClass::Car]);
    /// assert!(KittiClass::parse_list("car,car").unwrap_err().to_string().contains("car is listed twice"));
    /// assert!(KittiClass::parse_list("cyclist").is_err());
    /// ```
    pub fn parse_list(list: &str) -> Result<Vec<KittiClass>> {
        let mut classes = Vec::new();
        for c in list.split(',').map(str::trim).filter(|c| !c.is_empty()) {
            let class = KittiClass::parse(c).ok_or_else(|| {
                Error::config(format!("unknown KITTI class `{c}` (car, pedestrian)"))
            })?;
            if classes.contains(&class) {
                return Err(Error::config(format!("class {c} is listed twice")));
            }
            classes.push(class);
        }
        Ok(classes)
    }

    fn ids(self) -> (i32, i32) {
        match self {
            KittiClass::Car => (1, 2),
            KittiClass::Pedestrian => (4, 5),
        }
    }
}

/// TrackEval's KITTI class ids.
fn class_id(name: &str) -> Option<i32> {
    Some(match name.to_ascii_lowercase().as_str() {
        "car" | "car_2" => 1,
        "van" => 2,
        "truck" => 3,
        "pedestrian" => 4,
        "person" => 5,
        "cyclist" => 6,
        "tram" => 7,
        "misc" => 8,
        "dontcare" => 9,
        _ => return None,
    })
}

/// One KITTI sequence in memory.
#[derive(Debug, Clone, Copy)]
pub struct KittiSequenceInput<'a> {
    /// Ground-truth label rows (`label_02/<seq>.txt`), in file order.
    pub gt: &'a [KittiRow],
    /// Tracker rows, in file order.
    pub tracker: &'a [KittiRow],
    /// Number of frames (the seqmap's last column): valid frames are `0..seq_length`.
    pub seq_length: u32,
}

struct Loaded {
    /// Row index, class id; rows kept by the loader.
    rows: Vec<(u32, i32)>,
    by: ByFrame,
}

fn load(
    side: Side,
    rows: &[KittiRow],
    n: usize,
    seq: &str,
    files: Option<&MotFiles>,
) -> Result<(Loaded, Vec<Vec<BBox>>)> {
    let paths = files.map(|f| (f.gt.as_path(), f.tracker.as_path()));
    let mut kept = Vec::new();
    let mut ignore = vec![Vec::new(); n];
    for (i, r) in rows.iter().enumerate() {
        let lower = r.class.to_ascii_lowercase();
        if side == Side::Gt && lower == "dontcare" {
            if (r.frame as usize) < n {
                ignore[r.frame as usize].push(r.bbox);
            }
            continue;
        }
        if r.id < 0 {
            continue;
        }
        let Some(c) = class_id(&lower) else {
            return Err(Error::invalid(
                row_location(side, i, paths),
                format!(
                    "unknown KITTI class `{}` (expected Car, Van, Truck, Pedestrian, Person, Cyclist, Tram, Misc or DontCare)",
                    r.class
                ),
            ));
        };
        kept.push((i as u32, c));
    }
    if let Some(&(bad, _)) = kept
        .iter()
        .find(|(i, _)| rows[*i as usize].frame as usize >= n)
    {
        let mut frames: Vec<u32> = kept
            .iter()
            .map(|(i, _)| rows[*i as usize].frame)
            .filter(|&f| f as usize >= n)
            .collect();
        frames.sort_unstable();
        frames.dedup();
        let text = if side == Side::Gt {
            "Ground-truth"
        } else {
            "Tracking"
        };
        let shown: Vec<String> = frames.iter().take(10).map(|f| f.to_string()).collect();
        return Err(Error::invalid(
            row_location(side, bad as usize, paths),
            format!(
                "{text} data contains the following invalid timesteps in seq {seq}: {} (KITTI frames are 0-based and \
                 must be below {n}, the seqmap's frame count)",
                shown.join(", ")
            ),
        ));
    }
    let by = ByFrame::new(kept.len(), n, |k| rows[kept[k].0 as usize].frame as usize);
    Ok((Loaded { rows: kept, by }, ignore))
}

/// Evaluates one KITTI sequence for one class.
pub fn evaluate_kitti_sequence(
    seq: &KittiSequenceInput,
    class: KittiClass,
    metrics: MetricSet,
    files: Option<&MotFiles>,
) -> Result<MotMetrics> {
    Ok(preprocess(seq, class, files)?.evaluate(metrics))
}

/// TrackEval's `Kitti2DBox` loading and preprocessing of one sequence for one class.
pub fn preprocess(
    seq: &KittiSequenceInput,
    class: KittiClass,
    files: Option<&MotFiles>,
) -> Result<EvalSeq> {
    let name = files.map_or("<sequence>", |f| f.name.as_str());
    let paths = files.map(|f| (f.gt.as_path(), f.tracker.as_path()));
    let n = seq.seq_length as usize;
    let (gl, ignore) = load(Side::Gt, seq.gt, n, name, files)?;
    let (tl, _) = load(Side::Tracker, seq.tracker, n, name, files)?;
    let (cls, distractor) = class.ids();
    let (gt, tr) = (seq.gt, seq.tracker);

    let mut out = EvalSeq::builder(n);
    let mut lsap = Lsap::new();
    let (mut gsel, mut tsel, mut sim, mut cost, mut remove) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (
        mut matched,
        mut gt_ids,
        mut tr_ids,
        mut keep_g,
        mut kept_rows_g,
        mut kept_rows_t,
        mut buf,
    ) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    for t in 0..n {
        // (row index, class) of the boxes taking part, in file order.
        gsel.clear();
        gsel.extend(
            gl.by
                .rows(t)
                .iter()
                .map(|&k| gl.rows[k as usize])
                .filter(|&(_, c)| c == cls || c == distractor),
        );
        tsel.clear();
        tsel.extend(
            tl.by
                .rows(t)
                .iter()
                .map(|&k| tl.rows[k as usize])
                .filter(|&(_, c)| c == cls),
        );
        let (ng, nt) = (gsel.len(), tsel.len());
        sim.clear();
        for &(g, _) in &gsel {
            let gb = &gt[g as usize].bbox;
            sim.extend(tsel.iter().map(|&(r, _)| box_iou(gb, &tr[r as usize].bbox)));
        }
        remove.clear();
        remove.resize(nt, false);
        matched.clear();
        matched.resize(nt, false);
        if ng > 0 && nt > 0 {
            cost.clear();
            cost.extend(sim.iter().map(|&s| if s < 0.5 - EPS { -0.0 } else { -s }));
            for &(r, c) in lsap
                .solve_sparse(ng, nt, &cost)
                .expect("IoU matrix is finite")
            {
                if -cost[r * nt + c] > EPS {
                    matched[c] = true;
                    let (g, gc) = gsel[r];
                    let row = &gt[g as usize];
                    if gc == distractor || row.occluded > 2 || (row.truncated as i64) > 0 {
                        remove[c] = true;
                    }
                }
            }
        }
        for j in 0..nt {
            if matched[j] {
                continue;
            }
            let b = &tr[tsel[j].0 as usize].bbox;
            let too_small = b.y2 - b.y1 <= 25.0 + EPS;
            let in_ignore = ignore[t].iter().any(|reg| box_ioa(b, reg) > 0.5 + EPS);
            if too_small || in_ignore {
                remove[j] = true;
            }
        }
        keep_g.clear();
        keep_g.extend(gsel.iter().map(|&(g, c)| {
            let row = &gt[g as usize];
            row.occluded <= 2 && (row.truncated as i64) <= 0 && c == cls
        }));
        kept_rows_g.clear();
        kept_rows_g.extend(
            gsel.iter()
                .zip(&keep_g)
                .filter(|(_, k)| **k)
                .map(|(&(g, _), _)| g),
        );
        kept_rows_t.clear();
        kept_rows_t.extend(
            tsel.iter()
                .zip(&remove)
                .filter(|(_, r)| !**r)
                .map(|(&(r, _), _)| r),
        );
        // Unique ids after preprocessing (tracker first).
        if let Some((id, row)) = duplicate_in_frame(&kept_rows_t, |r| tr[r].id, &mut buf) {
            return Err(Error::invalid(
                row_location(Side::Tracker, row, paths),
                format!(
                    "Tracker predicts the same ID more than once in a single timestep (seq: {name}, frame: {t}, ids: {id})"
                ),
            ));
        }
        if let Some((id, row)) = duplicate_in_frame(&kept_rows_g, |r| gt[r].id, &mut buf) {
            return Err(Error::invalid(
                row_location(Side::Gt, row, paths),
                format!(
                    "Ground-truth has the same ID more than once in a single timestep (seq: {name}, frame: {t}, ids: {id})"
                ),
            ));
        }
        gt_ids.clear();
        gt_ids.extend(kept_rows_g.iter().map(|&g| gt[g as usize].id));
        tr_ids.clear();
        tr_ids.extend(kept_rows_t.iter().map(|&r| tr[r as usize].id));
        let (sim, keep_g, remove) = (&sim, &keep_g, &remove);
        out.push_frame(
            &gt_ids,
            &tr_ids,
            (0..ng).filter(|&i| keep_g[i]).flat_map(move |i| {
                (0..nt)
                    .filter(move |&j| !remove[j])
                    .map(move |j| sim[i * nt + j])
            }),
        );
    }
    Ok(out.finish())
}

//! A whole split at once: a ground-truth folder, a results folder, the benchmark's rules and the sequences
//! to score give every sequence's results and COMBINED — what `kestrel eval` runs and what the reference
//! tests call.
//!
//! Layouts (TrackEval's, with `SKIP_SPLIT_FOL=True`):
//! - MOTChallenge: `<gt>/<SEQ>/gt/gt.txt` and `<gt>/<SEQ>/seqinfo.ini` (its `seqLength`), results
//!   `<results>/<SEQ>.txt`. A MOT17 `-DPM` / `-SDP` sequence whose folder is missing uses the `-FRCNN` one
//!   (MOT17 ships the same ground truth three times); such a shared file is read once unless
//!   [`SplitConfig::reread_gt`].
//! - KITTI: `<gt>/label_02/<SEQ>.txt`, results `<results>/<SEQ>.txt`, sequences and lengths from the KITTI
//!   seqmap; each class is evaluated on its own.
//!
//! Sequences are evaluated in parallel (rayon) and combined in the order they were selected, as TrackEval's
//! `COMBINED_SEQ`.
//!
//! A MOTChallenge result that has no row at all through a long stretch of frames where the ground truth
//! has boxes to score is scored as TrackEval scores it (every box there a miss), and reported in
//! [`SplitResults::gaps`]: it is usually a result made for another split (`MOT17/val_half` results scored
//! against `MOT17/train`, whose first half they never saw), not a tracker that lost everyone.
//!
//! ```no_run
//! use kestrel::eval::{Benchmark, MetricSet, SequenceList, SplitConfig, SplitRules, evaluate_split};
//! let cfg = SplitConfig::new(SplitRules::Mot(Benchmark::Mot17), "MOT17/train", "results/my_tracker");
//! let res = evaluate_split(&cfg)?;
//! let all = &res.classes[0];
//! println!("{} sequences, HOTA {:.3}", all.sequences.len(), 100.0 * all.combined.hota());
//! print!("{}", res.table(true));
//! # Ok::<(), kestrel::Error>(())
//! ```

use super::kitti::{KittiClass, KittiSequenceInput, evaluate_kitti_sequence};
use super::mot::{MotFiles, SequenceInput, evaluate_mot_sequence_with};
use super::{Benchmark, MetricSet, MotMetrics, combine, results_json, table};
use crate::error::{Error, Location, Result};
use crate::io::mot::{MotRow, read_rows};
use rayon::prelude::*;
use serde_json::{Value, json};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// The rules a split is scored with.
#[derive(Debug, Clone, PartialEq)]
pub enum SplitRules {
    /// A MOTChallenge benchmark (its preprocessing), pedestrians.
    Mot(Benchmark),
    /// KITTI 2D box tracking: the sequences and their lengths come from the KITTI seqmap
    /// (`<seq> empty <first> <last>` per line), and each class is scored on its own.
    Kitti {
        /// The KITTI seqmap (`evaluate_tracking.seqmap.val`, ...).
        seqmap: PathBuf,
        /// The classes to score, in this order.
        classes: Vec<KittiClass>,
    },
}

/// Which sequences of a split are scored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SequenceList {
    /// MOTChallenge: every sequence folder of the ground-truth folder; KITTI: every sequence of the seqmap.
    All,
    /// The sequences that have a `<SEQ>.txt` in the results folder (for KITTI: those of the seqmap).
    Results,
    /// These names, in this order (for KITTI: those of the seqmap, in the seqmap's order).
    Names(Vec<String>),
    /// A TrackEval seqmap (header `name`, one sequence per line; MOTChallenge only).
    Seqmap(PathBuf),
}

/// What to evaluate and how.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitConfig {
    /// Benchmark rules.
    pub rules: SplitRules,
    /// The ground-truth folder (MOTChallenge: the split folder; KITTI: the folder holding `label_02/`).
    pub gt: PathBuf,
    /// The folder of `<SEQ>.txt` result files.
    pub results: PathBuf,
    /// Which sequences.
    pub sequences: SequenceList,
    /// Metric families (Count is always computed).
    pub metrics: MetricSet,
    /// Read a ground-truth file once per sequence even when several sequences share it, as TrackEval
    /// does (for like-for-like timings); the results are the same.
    pub reread_gt: bool,
    /// Worker threads; 0 runs in the current rayon pool (all cores unless the caller installed another).
    pub threads: usize,
}

impl SplitConfig {
    /// Every sequence, every metric family, the current thread pool.
    pub fn new(rules: SplitRules, gt: impl Into<PathBuf>, results: impl Into<PathBuf>) -> Self {
        SplitConfig {
            rules,
            gt: gt.into(),
            results: results.into(),
            sequences: SequenceList::All,
            metrics: MetricSet::default(),
            reread_gt: false,
            threads: 0,
        }
    }
}

/// One class's results (MOTChallenge has the one class, pedestrian).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassResults {
    /// The KITTI class; `None` for MOTChallenge.
    pub class: Option<KittiClass>,
    /// Each sequence, in the order selected.
    pub sequences: Vec<(String, MotMetrics)>,
    /// TrackEval's `COMBINED_SEQ` of them.
    pub combined: MotMetrics,
}

impl ClassResults {
    /// TrackEval's class name: `pedestrian` for MOTChallenge, `car` / `pedestrian` for KITTI.
    pub fn name(&self) -> &'static str {
        self.class.map_or("pedestrian", KittiClass::name)
    }

    fn from_sequences(class: Option<KittiClass>, sequences: Vec<(String, MotMetrics)>) -> Self {
        let all: Vec<MotMetrics> = sequences.iter().map(|(_, m)| m.clone()).collect();
        ClassResults {
            class,
            combined: combine(&all),
            sequences,
        }
    }
}

/// The results of a split.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitResults {
    /// `MOT15` ... `MOT20`, or `KITTI`.
    pub benchmark: &'static str,
    /// The tracker's name (the results folder's name), for table titles.
    pub tracker: String,
    /// The metric families computed.
    pub metrics: MetricSet,
    /// One entry per class: one for MOTChallenge, the configured classes for KITTI.
    pub classes: Vec<ClassResults>,
    /// MOTChallenge sequences whose results leave a long stretch of scored ground truth without a row
    /// (see [`CoverageGap`]), in the order the sequences were selected; empty for KITTI.
    pub gaps: Vec<CoverageGap>,
}

/// The longest stretch of a sequence's frames in which the results have no row although the ground truth
/// has boxes to score, when it is long enough to mislead: at least [`CoverageGap::MIN_FRAMES`] frames with
/// such boxes, and at least a tenth of the sequence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoverageGap {
    /// The sequence.
    pub sequence: String,
    /// First and last frame of the stretch (1-based, inclusive), bounded by frames with result rows or by
    /// the ends of the sequence.
    pub first: u32,
    /// Last frame of the stretch.
    pub last: u32,
    /// Frames of the stretch where the ground truth has boxes to score.
    pub gt_frames: u32,
    /// Ground-truth boxes to score in the stretch (each counts as a miss).
    pub gt_boxes: usize,
    /// `seqLength` of the sequence.
    pub seq_length: u32,
}

impl CoverageGap {
    /// The fewest frames with ground-truth boxes a stretch must hold to be reported: shorter ones are what
    /// a tracker's start-up (min hits) or a lost crowd leaves.
    pub const MIN_FRAMES: u32 = 10;

    /// The longest stretch of `1..=seq_length` without a `tracker` row whose frames hold `gt` boxes that
    /// are scored (`scored(row)`), when it is long enough to report.
    pub fn find(
        sequence: &str,
        gt: &[MotRow],
        tracker: &[MotRow],
        seq_length: u32,
        scored: impl Fn(&MotRow) -> bool,
    ) -> Option<CoverageGap> {
        let n = seq_length as usize;
        let mut boxes = vec![0usize; n + 1];
        let mut has_result = vec![false; n + 1];
        for r in gt.iter().filter(|r| scored(r)) {
            if let Some(b) = boxes.get_mut(r.frame as usize) {
                *b += 1;
            }
        }
        for r in tracker {
            if let Some(h) = has_result.get_mut(r.frame as usize) {
                *h = true;
            }
        }
        let mut best: Option<CoverageGap> = None;
        let mut start = 1;
        while start <= n {
            if has_result[start] {
                start += 1;
                continue;
            }
            let mut end = start;
            while end < n && !has_result[end + 1] {
                end += 1;
            }
            let stretch = &boxes[start..=end];
            let gap = CoverageGap {
                sequence: sequence.to_string(),
                first: start as u32,
                last: end as u32,
                gt_frames: stretch.iter().filter(|&&b| b > 0).count() as u32,
                gt_boxes: stretch.iter().sum(),
                seq_length,
            };
            if best.as_ref().is_none_or(|b| gap.gt_frames > b.gt_frames) {
                best = Some(gap);
            }
            start = end + 1;
        }
        best.filter(|g| g.gt_frames >= Self::MIN_FRAMES.max(seq_length.div_ceil(10)))
    }

    /// One line saying where and how much: `SEQ: frames A-B (N of its L frames), G ground-truth boxes in F
    /// frames`.
    pub fn describe(&self) -> String {
        format!(
            "{}: frames {}-{} ({} of its {} frames), {} ground-truth boxes in {} frames",
            self.sequence,
            self.first,
            self.last,
            self.last - self.first + 1,
            self.seq_length,
            self.gt_boxes,
            self.gt_frames
        )
    }

    /// The warning for a list of gaps (empty when there are none): a heading, one line per sequence, and
    /// the likely cause.
    pub fn warning(gaps: &[CoverageGap]) -> String {
        if gaps.is_empty() {
            return String::new();
        }
        let mut text = String::from(
            "warning: the results have no row through long stretches where the ground truth has boxes to \
             score (each box there counts as a miss):\n",
        );
        for g in gaps {
            text.push_str(&format!("  {}\n", g.describe()));
        }
        text.push_str(
            "  Results made for part of a sequence (such as MOT17/val_half, the second half of each \
             MOT17/train sequence) must be scored against that part's ground truth (--gt MOT17/val_half).\n",
        );
        text
    }
}

impl SplitResults {
    /// Every value at full precision in the layout of `shared/data/reference/trackeval/*.json`:
    /// MOTChallenge `{"benchmark", "sequences": {SEQ: {...}}, "COMBINED": {...}}`; KITTI
    /// `{"benchmark": "KITTI", "classes": {CLASS: {"sequences", "COMBINED"}}}`.
    pub fn to_json(&self) -> Value {
        if self.benchmark == "KITTI" {
            let classes: serde_json::Map<String, Value> = self
                .classes
                .iter()
                .map(|c| {
                    (
                        c.name().to_string(),
                        results_json(&c.sequences, &c.combined),
                    )
                })
                .collect();
            return json!({"benchmark": "KITTI", "classes": classes});
        }
        let mut v = match self.classes.first() {
            Some(c) => results_json(&c.sequences, &c.combined),
            None => json!({}),
        };
        v["benchmark"] = json!(self.benchmark);
        v
    }

    /// TrackEval-like tables, one block of families per class titled `<tracker>-<class>`; with
    /// `per_sequence` false only the COMBINED rows.
    pub fn table(&self, per_sequence: bool) -> String {
        let mut text = String::new();
        for c in &self.classes {
            let shown: &[(String, MotMetrics)] = if per_sequence { &c.sequences } else { &[] };
            let title = format!("{}-{}", self.tracker, c.name());
            text.push_str(&table(&title, shown, &c.combined, self.metrics));
        }
        text
    }
}

/// Evaluates a split (see the [module](self) for the layouts).
pub fn evaluate_split(cfg: &SplitConfig) -> Result<SplitResults> {
    evaluate_split_with_progress(cfg, &|_| {})
}

/// [`evaluate_split`], calling `on_sequence(selected)` as each sequence finishes (from the worker
/// threads), where `selected` is the number of sequences being scored: for a progress bar.
pub fn evaluate_split_with_progress(
    cfg: &SplitConfig,
    on_sequence: &(dyn Fn(usize) + Sync),
) -> Result<SplitResults> {
    if cfg.threads == 0 {
        return evaluate_in_pool(cfg, on_sequence);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads)
        .build()
        .map_err(|e| Error::caused(format!("cannot start {} threads", cfg.threads), e))?;
    pool.install(|| evaluate_in_pool(cfg, on_sequence))
}

fn evaluate_in_pool(
    cfg: &SplitConfig,
    on_sequence: &(dyn Fn(usize) + Sync),
) -> Result<SplitResults> {
    let tracker = cfg
        .results
        .file_name()
        .map_or("tracker".into(), |n| n.to_string_lossy().into_owned());
    let (benchmark, classes, gaps) = match &cfg.rules {
        SplitRules::Mot(b) => {
            let (class, gaps) = evaluate_mot(cfg, *b, on_sequence)?;
            (b.name(), vec![class], gaps)
        }
        SplitRules::Kitti { seqmap, classes } => (
            "KITTI",
            evaluate_kitti(cfg, seqmap, classes, on_sequence)?,
            Vec::new(),
        ),
    };
    Ok(SplitResults {
        benchmark,
        tracker,
        metrics: cfg.metrics,
        classes,
        gaps,
    })
}

/// The folder of a sequence's ground truth; a MOT17 `-DPM` / `-SDP` name whose folder is missing uses the
/// `-FRCNN` one.
fn mot_gt_dir(gt: &Path, seq: &str) -> PathBuf {
    let d = gt.join(seq);
    if !d.is_dir() {
        for det in ["-DPM", "-SDP"] {
            if let Some(base) = seq.strip_suffix(det) {
                let alt = gt.join(format!("{base}-FRCNN"));
                if alt.is_dir() {
                    return alt;
                }
            }
        }
    }
    d
}

/// The `<SEQ>` of every `<SEQ>.txt` in the results folder, sorted.
fn results_sequences(results: &Path) -> Result<Vec<String>> {
    let mut v = Vec::new();
    for entry in std::fs::read_dir(results).map_err(|e| Error::io(results, e))? {
        let entry = entry.map_err(|e| Error::io(results, e))?;
        if let Some(seq) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.strip_suffix(".txt"))
        {
            v.push(seq.to_string());
        }
    }
    v.sort();
    Ok(v)
}

/// Refuses a name listed twice (it would count twice in COMBINED) and an empty name; `source` is the
/// seqmap the names came from, if any.
fn check_names<'a>(names: impl Iterator<Item = &'a str>, source: Option<&Path>) -> Result<()> {
    let mut seen = HashSet::new();
    for n in names {
        let problem = if n.trim().is_empty() {
            "an empty sequence name was given (a stray comma or blank name in the list)".to_string()
        } else if !seen.insert(n) {
            format!("sequence {n} is listed twice (it would count twice in COMBINED)")
        } else {
            continue;
        };
        return Err(match source {
            Some(p) => Error::invalid(Location::file(p), problem),
            None => Error::config(problem),
        });
    }
    Ok(())
}

/// The error of a file a sequence needs, named as TrackEval names it.
fn require_file(path: &Path, what: &str, seq: &str) -> Result<()> {
    if path.is_file() {
        return Ok(());
    }
    Err(Error::invalid(
        Location::file(path),
        format!("{what} for sequence {seq}"),
    ))
}

/// One MOTChallenge sequence to score.
struct MotJob {
    files: MotFiles,
    seq_length: u32,
}

fn evaluate_mot(
    cfg: &SplitConfig,
    benchmark: Benchmark,
    on_sequence: &(dyn Fn(usize) + Sync),
) -> Result<(ClassResults, Vec<CoverageGap>)> {
    let (gt, results) = (cfg.gt.as_path(), cfg.results.as_path());
    let (seqs, source) = match &cfg.sequences {
        SequenceList::Names(n) => (n.clone(), None),
        SequenceList::Seqmap(map) => (crate::io::layout::read_seqmap(map)?, Some(map.as_path())),
        SequenceList::Results => (results_sequences(results)?, None),
        SequenceList::All => (
            crate::io::layout::read_split(gt)?
                .into_iter()
                .map(|s| s.name)
                .collect(),
            None,
        ),
    };
    check_names(seqs.iter().map(String::as_str), source)?;
    if seqs.is_empty() {
        let dir = match (&cfg.sequences, source) {
            (_, Some(map)) => map,
            (SequenceList::Results, None) => results,
            _ => gt,
        };
        return Err(Error::invalid(
            Location::file(dir),
            "No sequences are selected to be evaluated",
        ));
    }
    let mut jobs = Vec::with_capacity(seqs.len());
    for s in &seqs {
        let dir = mot_gt_dir(gt, s);
        let ini = dir.join("seqinfo.ini");
        require_file(&ini, "ini file does not exist", s)?;
        let gt_file = dir.join("gt/gt.txt");
        require_file(&gt_file, "GT file not found", s)?;
        let tracker = results.join(format!("{s}.txt"));
        require_file(&tracker, "Tracker file not found", s)?;
        let info = crate::io::seqinfo::SeqInfo::read(&ini)?;
        jobs.push(MotJob {
            files: MotFiles {
                name: s.clone(),
                gt: gt_file,
                tracker,
            },
            seq_length: info.seq_length,
        });
    }
    // A ground-truth file used by several sequences (MOT17's -DPM/-FRCNN/-SDP sharing the -FRCNN folder) is
    // read once.
    let mut shared_gt: HashMap<PathBuf, Vec<MotRow>> = HashMap::new();
    if !cfg.reread_gt {
        let mut uniq: Vec<&PathBuf> = jobs.iter().map(|j| &j.files.gt).collect();
        uniq.sort();
        uniq.dedup();
        if uniq.len() < jobs.len() {
            let parsed: Vec<(PathBuf, Result<Vec<MotRow>>)> = uniq
                .par_iter()
                .map(|p| ((*p).clone(), read_rows(p)))
                .collect();
            for (p, r) in parsed {
                shared_gt.insert(p, r?);
            }
        }
    }
    let n = jobs.len();
    // The rows TrackEval scores (rule 5 of `mot`): flagged, and pedestrians except for MOT15.
    let scored = |r: &MotRow| r.conf as i64 != 0 && (benchmark == Benchmark::Mot15 || r.class == 1);
    let res: Vec<Result<(MotMetrics, Option<CoverageGap>)>> = jobs
        .par_iter()
        .map(|j| {
            let r = (|| {
                let own;
                let gt = match shared_gt.get(&j.files.gt) {
                    Some(gt) => gt,
                    None => {
                        own = read_rows(&j.files.gt)?;
                        &own
                    }
                };
                let tr = read_rows(&j.files.tracker)?;
                let input = SequenceInput {
                    gt,
                    tracker: &tr,
                    seq_length: j.seq_length,
                };
                let m = evaluate_mot_sequence_with(&input, benchmark, cfg.metrics, Some(&j.files))?;
                let gap = CoverageGap::find(&j.files.name, gt, &tr, j.seq_length, scored);
                Ok((m, gap))
            })();
            on_sequence(n);
            r
        })
        .collect();
    let mut per_seq = Vec::with_capacity(n);
    let mut gaps = Vec::new();
    for (j, r) in jobs.iter().zip(res) {
        let (m, gap) = r?;
        per_seq.push((j.files.name.clone(), m));
        gaps.extend(gap);
    }
    Ok((ClassResults::from_sequences(None, per_seq), gaps))
}

fn evaluate_kitti(
    cfg: &SplitConfig,
    seqmap: &Path,
    classes: &[KittiClass],
    on_sequence: &(dyn Fn(usize) + Sync),
) -> Result<Vec<ClassResults>> {
    let (gt, results) = (cfg.gt.as_path(), cfg.results.as_path());
    let mut entries: Vec<(String, u32)> = crate::io::kitti::read_kitti_seqmap(seqmap)?
        .into_iter()
        .map(|e| (e.name, e.last_frame))
        .collect();
    check_names(entries.iter().map(|(n, _)| n.as_str()), Some(seqmap))?;
    match &cfg.sequences {
        SequenceList::All => {}
        SequenceList::Names(names) => {
            check_names(names.iter().map(String::as_str), None)?;
            entries.retain(|(n, _)| names.contains(n));
        }
        SequenceList::Results => {
            entries.retain(|(n, _)| results.join(format!("{n}.txt")).is_file());
        }
        SequenceList::Seqmap(p) => {
            return Err(Error::invalid(
                Location::file(p),
                "KITTI takes its sequences from the KITTI seqmap of its rules; give names instead",
            ));
        }
    }
    if entries.is_empty() {
        return Err(Error::invalid(
            Location::file(seqmap),
            "No sequences are selected to be evaluated",
        ));
    }
    if classes.is_empty() {
        return Err(Error::config("no KITTI class to evaluate"));
    }
    if let Some(c) = classes
        .iter()
        .enumerate()
        .find_map(|(k, c)| classes[..k].contains(c).then_some(c))
    {
        return Err(Error::config(format!("class {} is listed twice", c.name())));
    }
    let n = entries.len();
    let per_seq: Vec<Result<Vec<MotMetrics>>> = entries
        .par_iter()
        .map(|(name, len)| {
            let files = MotFiles {
                name: name.clone(),
                gt: gt.join("label_02").join(format!("{name}.txt")),
                tracker: results.join(format!("{name}.txt")),
            };
            let r = require_file(&files.gt, "GT file not found", name)
                .and_then(|()| require_file(&files.tracker, "Tracker file not found", name))
                .and_then(|()| {
                    let g = crate::io::kitti::read_kitti(&files.gt)?;
                    let t = crate::io::kitti::read_kitti(&files.tracker)?;
                    let input = KittiSequenceInput {
                        gt: &g,
                        tracker: &t,
                        seq_length: *len,
                    };
                    classes
                        .iter()
                        .map(|&c| evaluate_kitti_sequence(&input, c, cfg.metrics, Some(&files)))
                        .collect()
                });
            on_sequence(n);
            r
        })
        .collect();
    let mut per_seq_ok = Vec::with_capacity(n);
    for r in per_seq {
        per_seq_ok.push(r?);
    }
    Ok(classes
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            let seqs = entries
                .iter()
                .zip(&per_seq_ok)
                .map(|((name, _), r)| (name.clone(), r[k].clone()))
                .collect();
            ClassResults::from_sequences(Some(c), seqs)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-sequence MOTChallenge split and results folder under the system temp dir.
    fn split(name: &str, gt: &str, results: &str) -> (PathBuf, PathBuf) {
        let root =
            std::env::temp_dir().join(format!("kestrel_split_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let seq = root.join("gt/SEQ-01");
        std::fs::create_dir_all(seq.join("gt")).unwrap();
        std::fs::write(
            seq.join("seqinfo.ini"),
            "[Sequence]\nname=SEQ-01\nimDir=img1\nframeRate=30\nseqLength=3\nimWidth=640\n\
             imHeight=480\nimExt=.jpg\n",
        )
        .unwrap();
        std::fs::write(seq.join("gt/gt.txt"), gt).unwrap();
        std::fs::create_dir_all(root.join("res")).unwrap();
        std::fs::write(root.join("res/SEQ-01.txt"), results).unwrap();
        (root.join("gt"), root.join("res"))
    }

    /// One pedestrian over 3 frames; the tracker finds it in frames 1 and 2 and puts a false positive in
    /// frame 3: TP 2, FN 1, FP 1, so MOTA = 1 - (1 + 1) / 3 = 1/3.
    #[test]
    fn hand_computed_split() {
        let (gt, res) = split(
            "hand",
            "1,1,0,0,10,20,1,1,1\n2,1,0,0,10,20,1,1,1\n3,1,0,0,10,20,1,1,1\n",
            "1,5,0,0,10,20,1,-1,-1,-1\n2,5,0,0,10,20,1,-1,-1,-1\n3,6,300,0,10,20,1,-1,-1,-1\n",
        );
        let cfg = SplitConfig::new(SplitRules::Mot(Benchmark::Mot17), &gt, &res);
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let r = evaluate_split_with_progress(&cfg, &|n| {
            assert_eq!(n, 1);
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(calls.into_inner(), 1);
        assert_eq!((r.benchmark, r.tracker.as_str()), ("MOT17", "res"));
        let c = &r.classes[0];
        assert_eq!(c.sequences.len(), 1);
        let clear = c.combined.clear.as_ref().unwrap();
        assert_eq!((clear.clr_tp, clear.clr_fn, clear.clr_fp), (2, 1, 1));
        assert!((c.combined.mota() - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(r.to_json()["benchmark"], "MOT17");
        assert!(r.table(false).contains("res-pedestrian"));
        assert!(r.gaps.is_empty());
    }

    /// Ground truth in frames 1-30 (two pedestrians, plus an unflagged row and a non-pedestrian that are not
    /// scored); results only in frames 1-3 and 25-30: the stretch 4-24 holds 21 frames with 42 boxes. A tenth
    /// of 30 frames is 3, so the 10-frame minimum decides: a 9-frame stretch is not reported.
    #[test]
    fn coverage_gap_by_hand() {
        let row = |frame: u32, id: i64, conf: f64, class: i32| {
            let mut r = MotRow::result(
                frame,
                id,
                crate::geometry::BBox::from_tlwh(0.0, 0.0, 5.0, 5.0),
                conf,
            );
            r.class = class;
            r
        };
        let mut gt = Vec::new();
        for f in 1..=30 {
            gt.push(row(f, 1, 1.0, 1));
            gt.push(row(f, 2, 1.0, 1));
            gt.push(row(f, 3, 0.0, 1));
            gt.push(row(f, 4, 1.0, 7));
        }
        let scored = |r: &MotRow| r.conf as i64 != 0 && r.class == 1;
        let tracker: Vec<MotRow> = (1..=3).chain(25..=30).map(|f| row(f, 9, 1.0, -1)).collect();
        let g = CoverageGap::find("S", &gt, &tracker, 30, scored).unwrap();
        assert_eq!(
            (g.first, g.last, g.gt_frames, g.gt_boxes, g.seq_length),
            (4, 24, 21, 42, 30)
        );
        assert_eq!(
            g.describe(),
            "S: frames 4-24 (21 of its 30 frames), 42 ground-truth boxes in 21 frames"
        );
        let w = CoverageGap::warning(std::slice::from_ref(&g));
        assert!(
            w.starts_with("warning: the results have no row through long stretches"),
            "{w}"
        );
        assert!(w.contains("\n  S: frames 4-24"), "{w}");
        assert!(w.contains("--gt MOT17/val_half"), "{w}");
        assert_eq!(CoverageGap::warning(&[]), "");
        // Results in 1-3 and 13-30: the longest stretch is 4-12, 9 frames: not reported.
        let tracker: Vec<MotRow> = (1..=3).chain(13..=30).map(|f| row(f, 9, 1.0, -1)).collect();
        assert_eq!(CoverageGap::find("S", &gt, &tracker, 30, scored), None);
        // With 10 empty frames it is; frames without scored ground truth do not count toward the 10.
        let tracker: Vec<MotRow> = (1..=3).chain(14..=30).map(|f| row(f, 9, 1.0, -1)).collect();
        assert_eq!(
            CoverageGap::find("S", &gt, &tracker, 30, scored)
                .unwrap()
                .gt_frames,
            10
        );
        let sparse: Vec<MotRow> = gt.iter().filter(|r| r.frame != 8).cloned().collect();
        assert_eq!(CoverageGap::find("S", &sparse, &tracker, 30, scored), None);
        // A long sequence needs a tenth of its frames: 10 of 200 is too few, 20 enough.
        let tracker: Vec<MotRow> = (1..=3)
            .chain(14..=200)
            .map(|f| row(f, 9, 1.0, -1))
            .collect();
        let mut long_gt = gt.clone();
        long_gt.extend((31..=200).map(|f| row(f, 1, 1.0, 1)));
        assert_eq!(
            CoverageGap::find("S", &long_gt, &tracker, 200, scored),
            None
        );
        let tracker: Vec<MotRow> = (1..=3)
            .chain(24..=200)
            .map(|f| row(f, 9, 1.0, -1))
            .collect();
        assert_eq!(
            CoverageGap::find("S", &long_gt, &tracker, 200, scored)
                .unwrap()
                .gt_frames,
            20
        );
        // No result at all: the whole sequence.
        let g = CoverageGap::find("S", &gt, &[], 30, scored).unwrap();
        assert_eq!((g.first, g.last, g.gt_frames), (1, 30, 30));
    }

    #[test]
    fn selection_errors_name_the_problem() {
        let (gt, res) = split("errors", "1,1,0,0,10,20,1,1,1\n", "");
        let mut cfg = SplitConfig::new(SplitRules::Mot(Benchmark::Mot17), &gt, &res);
        cfg.sequences = SequenceList::Names(vec!["SEQ-01".into(), "SEQ-01".into()]);
        let e = evaluate_split(&cfg).unwrap_err().to_string();
        assert!(e.contains("sequence SEQ-01 is listed twice"), "{e}");
        cfg.sequences = SequenceList::Names(vec!["SEQ-01".into(), " ".into()]);
        let e = evaluate_split(&cfg).unwrap_err().to_string();
        assert!(e.contains("an empty sequence name"), "{e}");
        cfg.sequences = SequenceList::Names(vec!["SEQ-02".into()]);
        let e = evaluate_split(&cfg).unwrap_err().to_string();
        assert!(
            e.ends_with("ini file does not exist for sequence SEQ-02"),
            "{e}"
        );
        std::fs::remove_file(res.join("SEQ-01.txt")).unwrap();
        cfg.sequences = SequenceList::Results;
        let e = evaluate_split(&cfg).unwrap_err().to_string();
        assert!(e.contains("No sequences are selected"), "{e}");
        cfg.sequences = SequenceList::All;
        let e = evaluate_split(&cfg).unwrap_err().to_string();
        assert!(
            e.contains("Tracker file not found for sequence SEQ-01"),
            "{e}"
        );
    }
}

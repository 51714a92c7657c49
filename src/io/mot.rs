//! MOTChallenge text files: detections (`det.txt`), ground truth (`gt.txt`) and tracker results.
//!
//! One box per line, no header, 6 to 10 columns separated by commas (spaces around them allowed) or by
//! white space; rows may come in any order; blank lines are skipped; one trailing comma is tolerated
//! (TrackEval's reader drops a trailing empty field too). The columns, by position:
//!
//! | # | name | meaning | absent |
//! |---|---|---|---|
//! | 1 | `frame` | 1-based frame number | required |
//! | 2 | `id` | track / object id; `-1` in detection files | required |
//! | 3-6 | `bb_left`, `bb_top`, `bb_width`, `bb_height` | box in pixels, top-left corner + size | required |
//! | 7 | `conf` | detection score, gt "consider" flag (1/0), or tracker confidence | -1 |
//! | 8 | `class` | MOT16/17/20 gt class (1 = pedestrian); -1 in result files | -1 |
//! | 9 | `visibility` | MOT16/17/20 gt visibility ratio | -1 |
//! | 8-10 | `x`, `y`, `z` | in 10-column files (MOT15 gt, results, detections): world coordinates | -1 |
//!
//! Ten-column rows are read positionally the way TrackEval reads them: `world` = columns 8-10, and also
//! `class` = column 8 truncated to an integer and `visibility` = column 9 (both -1 in the result and
//! detection files this library writes; MOT15's world coordinates there are not classes, but TrackEval
//! never looks at MOT15 gt classes).
//!
//! ```
//! use kestrel::io::mot::{parse_rows, write_results, read_rows};
//! use std::path::Path;
//! let rows = parse_rows("2,7,10,20,30,40,0.9,-1,-1,-1\n1,3,1.5,2.5,3,4,1\n", Path::new("res.txt")).unwrap();
//! assert_eq!(rows.len(), 2);
//! assert_eq!((rows[0].frame, rows[0].id, rows[0].bbox.tlwh()), (2, 7, [10.0, 20.0, 30.0, 40.0]));
//! assert_eq!(rows[1].class, -1); // 7-column row: no class column
//!
//! let dir = std::env::temp_dir().join(format!("kestrel-mot-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let out = dir.join("res.txt");
//! write_results(&out, &rows).unwrap(); // sorted by frame, then id
//! assert_eq!(std::fs::read_to_string(&out).unwrap(),
//!            "1,3,1.5,2.5,3,4,1,-1,-1,-1\n2,7,10,20,30,40,0.9,-1,-1,-1\n");
//! assert_eq!(read_rows(&out).unwrap()[1], rows[0]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use crate::error::{Error, Location, Result};
use crate::geometry::BBox;
use crate::io::atomic::write_atomic;
use crate::io::text::{LineCtx, MAX_FIELDS, is_blank, numbered_lines, read_text, split_fields};
use crate::types::{Detection, Track};
use std::io::Write;
use std::ops::RangeInclusive;
use std::path::Path;

/// Column names of the 6..9-column layout, for error messages.
const NAMES: [&str; 9] = [
    "frame",
    "id",
    "bb_left",
    "bb_top",
    "bb_width",
    "bb_height",
    "conf",
    "class",
    "visibility",
];

/// One row of a MOTChallenge file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotRow {
    /// 1-based frame number.
    pub frame: u32,
    /// Object / track id (`-1` in detection files).
    pub id: i64,
    /// The box (from columns 3-6, top-left + size).
    pub bbox: BBox,
    /// Column 7: detection score, gt flag (1 = evaluate, 0 = ignore), or tracker confidence; -1 if absent.
    pub conf: f64,
    /// Column 8 as an integer: gt class (1 = pedestrian, ...); -1 if absent.
    pub class: i32,
    /// Column 9: gt visibility in [0, 1]; -1 if absent.
    pub visibility: f64,
    /// Columns 8-10 of 10-column rows (world coordinates in MOT15 gt); -1 otherwise.
    pub world: [f64; 3],
}

impl MotRow {
    /// A result row: frame, id, box and confidence; class, visibility and world -1.
    pub fn result(frame: u32, id: i64, bbox: BBox, conf: f64) -> MotRow {
        MotRow {
            frame,
            id,
            bbox,
            conf,
            class: -1,
            visibility: -1.0,
            world: [-1.0; 3],
        }
    }
}

/// Parses one non-blank line. `finite` rejects NaN and infinities in every numeric column; without it,
/// box and conf may be non-finite (the detection reader checks them itself, to drop them on request).
#[inline]
fn parse_line(line: &str, ctx: LineCtx, finite: bool) -> Result<MotRow> {
    let mut f = [""; MAX_FIELDS];
    let n = split_fields(line, &mut f);
    if !(6..=10).contains(&n) {
        return Err(ctx.invalid(format!(
            "expected 6 to 10 fields (frame, id, bb_left, bb_top, bb_width, bb_height[, conf, class, \
             visibility] or [, conf, x, y, z]), found {n}{}{}",
            if n > MAX_FIELDS { " or more" } else { "" },
            if n == 11 {
                " (an 11th column is the ttc_s of `kestrel track --ttc`: track without --ttc for files \
                 that eval and refine read)"
            } else {
                ""
            }
        )));
    }
    let num = |i: usize, name: &str| {
        if finite {
            ctx.finite(name, f[i])
        } else {
            ctx.f64(name, f[i])
        }
    };
    let frame = ctx.int_in(
        "frame",
        f[0],
        1,
        u32::MAX as i64,
        "a 1-based frame number (an integer >= 1)",
    )? as u32;
    let id = ctx.int("id", f[1])?;
    let left = num(2, NAMES[2])?;
    let top = num(3, NAMES[3])?;
    let width = num(4, NAMES[4])?;
    let height = num(5, NAMES[5])?;
    let conf = if n >= 7 { num(6, NAMES[6])? } else { -1.0 };
    let mut row = MotRow {
        frame,
        id,
        bbox: BBox::from_tlwh(left, top, width, height),
        conf,
        class: -1,
        visibility: -1.0,
        world: [-1.0; 3],
    };
    if n == 10 {
        let x = ctx.finite("x", f[7])?;
        let y = ctx.finite("y", f[8])?;
        let z = ctx.finite("z", f[9])?;
        row.world = [x, y, z];
        // TrackEval reads column 8 with `astype(int)`: truncation toward zero.
        if x.abs() < i32::MAX as f64 {
            row.class = x.trunc() as i32;
        } else {
            return Err(ctx.err("x", "a number within the 32-bit integer range", f[7]));
        }
        row.visibility = y;
    } else {
        if n >= 8 {
            row.class = ctx.int_in(
                "class",
                f[7],
                i32::MIN as i64,
                i32::MAX as i64,
                "an integer class",
            )? as i32;
        }
        if n >= 9 {
            row.visibility = ctx.finite("visibility", f[8])?;
        }
    }
    Ok(row)
}

fn parse_into(
    text: &str,
    path: &Path,
    finite: bool,
    mut sink: impl FnMut(usize, MotRow) -> Result<()>,
) -> Result<()> {
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            continue;
        }
        let row = parse_line(
            line,
            LineCtx {
                path,
                line: line_no,
            },
            finite,
        )?;
        sink(line_no, row)?;
    }
    Ok(())
}

/// Parses MOTChallenge rows from text (in file order). `path_for_errors` only names the source in errors.
/// Every numeric column must be finite.
pub fn parse_rows(text: &str, path_for_errors: &Path) -> Result<Vec<MotRow>> {
    // Roughly 40 bytes per row: one allocation for typical files.
    let mut rows = Vec::with_capacity(text.len() / 40 + 1);
    parse_into(text, path_for_errors, true, |_, r| {
        rows.push(r);
        Ok(())
    })?;
    Ok(rows)
}

/// Reads a MOTChallenge file (ground truth, results, or detections as raw rows), in file order.
pub fn read_rows(path: &Path) -> Result<Vec<MotRow>> {
    let text = read_text(path)?;
    parse_rows(&text, path)
}

/// Reads a tracker result file and checks what TrackEval requires besides the format: ids >= 0 and
/// unique within each frame (a repeated id is an error naming the line of its second occurrence).
/// Rows are returned in file order.
pub fn read_results(path: &Path) -> Result<Vec<MotRow>> {
    let text = read_text(path)?;
    parse_results(&text, path)
}

/// Parses tracker results from text (see [`read_results`]).
pub fn parse_results(text: &str, path_for_errors: &Path) -> Result<Vec<MotRow>> {
    let path = path_for_errors;
    let mut rows = Vec::with_capacity(text.len() / 40 + 1);
    let mut keys: Vec<(u32, i64, usize)> = Vec::with_capacity(text.len() / 40 + 1);
    parse_into(text, path, true, |line, r| {
        if r.id < 0 {
            return Err(Error::parse(
                path,
                line,
                "id",
                "a track id >= 0 in a result file",
                r.id.to_string(),
            ));
        }
        keys.push((r.frame, r.id, line));
        rows.push(r);
        Ok(())
    })?;
    keys.sort_unstable();
    if let Some(w) = keys
        .windows(2)
        .find(|w| w[0].0 == w[1].0 && w[0].1 == w[1].1)
    {
        return Err(Error::invalid(
            Location::line(path, w[1].2),
            format!(
                "id {} appears twice in frame {} (first on line {}); ids must be unique within a frame",
                w[0].1, w[0].0, w[0].2
            ),
        ));
    }
    Ok(rows)
}

/// How [`read_detections`] treats unusable detections.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DetOptions {
    /// Drop detections whose box or score is NaN / infinite or whose width or height is <= 0, counting
    /// them in [`FrameDets::skipped`], instead of failing on the first one.
    pub skip_invalid: bool,
    /// Drop detections scoring below this (counted in [`FrameDets::below_min_score`]).
    pub min_score: Option<f64>,
}

/// Detections grouped by frame, each frame's detections in file order.
///
/// ```
/// use kestrel::io::mot::{DetOptions, parse_detections};
/// use std::path::Path;
/// let text = "3,-1,0,0,10,10,0.9\n1,-1,5,5,2,2,0.5\n3,-1,1,1,0,4,0.8\n";
/// let opts = DetOptions { skip_invalid: true, ..Default::default() };
/// let dets = parse_detections(text, Path::new("det.txt"), &opts).unwrap();
/// assert_eq!(dets.frames(), 1..=3);
/// assert_eq!(dets.get(1).len(), 1);
/// assert!(dets.get(2).is_empty());
/// assert_eq!(dets.get(3)[0].score, 0.9);
/// assert_eq!(dets.skipped(), 1); // the zero-width box
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDets {
    /// First frame holding a detection (1 when there are none).
    pub first_frame: u32,
    /// Last frame holding a detection (0 when there are none, so that [`frames`](Self::frames) is empty).
    pub last_frame: u32,
    /// The frames holding detections, increasing. Only those are indexed, so that the memory held is
    /// proportional to the detections, whatever frame numbers the file names.
    with_dets: Vec<u32>,
    /// `dets[offsets[k]..offsets[k + 1]]` are frame `with_dets[k]`'s detections.
    offsets: Vec<usize>,
    dets: Vec<Detection>,
    skipped: usize,
    below_min_score: usize,
}

impl FrameDets {
    /// Groups `(frame, detection)` pairs by frame, keeping the given order within a frame (for
    /// detections from another source: a detector, a simulator, KITTI files). Frames may start at 0.
    pub fn from_detections(rows: Vec<(u32, Detection)>) -> Result<FrameDets> {
        group_by_frame(rows, 0, 0, Path::new("<detections>"))
    }

    /// The detections of `frame` (empty outside the file's frame range).
    #[inline]
    pub fn get(&self, frame: u32) -> &[Detection] {
        if frame < self.first_frame || frame > self.last_frame {
            return &[];
        }
        let k = if self.with_dets.len() as u64 == u64::from(self.last_frame - self.first_frame) + 1
        {
            // Every frame of the range holds detections (the usual case): no search.
            (frame - self.first_frame) as usize
        } else {
            match self.with_dets.binary_search(&frame) {
                Ok(k) => k,
                Err(_) => return &[],
            }
        };
        &self.dets[self.offsets[k]..self.offsets[k + 1]]
    }

    /// First to last frame holding a detection (empty when the file has none).
    pub fn frames(&self) -> RangeInclusive<u32> {
        self.first_frame..=self.last_frame
    }

    /// Detections dropped as invalid under [`DetOptions::skip_invalid`].
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Detections dropped by [`DetOptions::min_score`].
    pub fn below_min_score(&self) -> usize {
        self.below_min_score
    }

    /// Number of detections kept.
    pub fn len(&self) -> usize {
        self.dets.len()
    }

    /// Whether no detection was kept.
    pub fn is_empty(&self) -> bool {
        self.dets.is_empty()
    }

    /// `(frame, detections)` for every frame of [`frames`](Self::frames), empty frames included.
    pub fn iter(&self) -> impl Iterator<Item = (u32, &[Detection])> + '_ {
        self.frames().map(move |f| (f, self.get(f)))
    }
}

/// Frame spans above this are refused rather than allocating an index for them.
const MAX_FRAME_SPAN: u32 = super::MAX_FRAMES;

/// The largest coordinate or size a detection may have, in pixels. Far beyond any image, and small enough
/// that a box's corners keep its size exactly (at 1e200 a width of 62 vanishes into rounding).
const MAX_DET_COORD: f64 = 1e7;

/// The first of a row's box and conf values that is not finite, as (column, value): what readers and
/// writers both refuse.
fn non_finite(row: &MotRow) -> Option<(&'static str, f64)> {
    let [l, t, w, h] = row.bbox.tlwh();
    [
        ("bb_left", l),
        ("bb_top", t),
        ("bb_width", w),
        ("bb_height", h),
        ("conf", row.conf),
    ]
    .into_iter()
    .find(|(_, v)| !v.is_finite())
}

/// Why a parsed detection is unusable, as (column, expectation), or `None` if it is fine.
pub(crate) fn det_problem(row: &MotRow) -> Option<(&'static str, &'static str, f64)> {
    if let Some((name, v)) = non_finite(row) {
        return Some((name, "a finite number", v));
    }
    let [l, t, w, h] = row.bbox.tlwh();
    for (name, v) in [("bb_left", l), ("bb_top", t)] {
        if v.abs() > MAX_DET_COORD {
            return Some((name, "a coordinate within ±10000000 pixels", v));
        }
    }
    for (name, v) in [("bb_width", w), ("bb_height", h)] {
        if v > MAX_DET_COORD {
            return Some((name, "a size of at most 10000000 pixels", v));
        }
    }
    if w <= 0.0 {
        return Some(("bb_width", "a width > 0", w));
    }
    if h <= 0.0 {
        return Some(("bb_height", "a height > 0", h));
    }
    None
}

/// Parses detections from text (see [`read_detections`]).
pub fn parse_detections(
    text: &str,
    path_for_errors: &Path,
    opts: &DetOptions,
) -> Result<FrameDets> {
    let path = path_for_errors;
    let mut rows: Vec<(u32, Detection)> = Vec::with_capacity(text.len() / 40 + 1);
    let mut skipped = 0;
    let mut below = 0;
    parse_into(text, path, false, |line, row| {
        if let Some((field, expected, v)) = det_problem(&row) {
            if opts.skip_invalid {
                skipped += 1;
                return Ok(());
            }
            let found = fmt_found(v);
            return Err(Error::parse(path, line, field, expected, found));
        }
        if let Some(min) = opts.min_score
            && row.conf < min
        {
            below += 1;
            return Ok(());
        }
        rows.push((
            row.frame,
            Detection::with_class(row.bbox, row.conf, row.class),
        ));
        Ok(())
    })?;
    group_by_frame(rows, skipped, below, path)
}

fn fmt_found(v: f64) -> String {
    if v.is_nan() {
        "NaN".to_string()
    } else if v.is_finite() && v.abs() >= 1e16 {
        // `{}` writes every digit of 1e200; the exponent form is what such a file holds.
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Groups by frame with a stable sort, keeping file order within a frame (the reference drivers take a
/// frame's rows in file order, and the trackers' results depend on that order). Files written frame by
/// frame are one sorted run, which the sort passes over in O(n). Only frames holding detections are
/// indexed: a file naming frames 1 and 40,000,000 costs two index entries, not forty million.
fn group_by_frame(
    mut rows: Vec<(u32, Detection)>,
    skipped: usize,
    below: usize,
    path: &Path,
) -> Result<FrameDets> {
    rows.sort_by_key(|r| r.0);
    let (Some(&(first, _)), Some(&(last, _))) = (rows.first(), rows.last()) else {
        return Ok(FrameDets {
            first_frame: 1,
            last_frame: 0,
            with_dets: Vec::new(),
            offsets: vec![0],
            dets: Vec::new(),
            skipped,
            below_min_score: below,
        });
    };
    if last - first > MAX_FRAME_SPAN {
        return Err(Error::invalid(
            Location::file(path),
            format!(
                "frames span {first}..{last}: more than {MAX_FRAME_SPAN} frames in one sequence"
            ),
        ));
    }
    let mut with_dets = Vec::new();
    let mut offsets = vec![0];
    let mut dets = Vec::with_capacity(rows.len());
    for (f, d) in rows {
        if with_dets.last() != Some(&f) {
            if !with_dets.is_empty() {
                offsets.push(dets.len());
            }
            with_dets.push(f);
        }
        dets.push(d);
    }
    offsets.push(dets.len());
    Ok(FrameDets {
        first_frame: first,
        last_frame: last,
        with_dets,
        offsets,
        dets,
        skipped,
        below_min_score: below,
    })
}

/// Reads a MOTChallenge detection file, grouped by frame. A box or score that is NaN or infinite, or a
/// width or height <= 0, is an error naming the file, line and column — or, with
/// [`DetOptions::skip_invalid`], the detection is dropped and counted in [`FrameDets::skipped`]. The
/// class column (8, when present) becomes [`Detection::class`].
pub fn read_detections(path: &Path, opts: &DetOptions) -> Result<FrameDets> {
    let text = read_text(path)?;
    parse_detections(&text, path, opts)
}

/// How numbers are printed by the writers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Fixed decimals for box coordinates (`Some(2)` prints like the reference trackers' `%.2f`);
    /// `None` prints the shortest text that reads back to the identical `f64`.
    pub decimals: Option<usize>,
    /// Fixed decimals for the confidence column (ByteTrack's reference writes scores `%.2f`, SORT's
    /// writes `1`); `None`: shortest round-trip text.
    pub conf_decimals: Option<usize>,
}

/// Writes `v` with `decimals`, or shortest round-trip.
#[inline]
fn put(w: &mut dyn Write, v: f64, decimals: Option<usize>) -> std::io::Result<()> {
    match decimals {
        Some(d) => write!(w, "{v:.d$}"),
        None => write!(w, "{v}"),
    }
}

/// Checks rows before writing: frames >= 1, finite box and conf, ids >= 0 when `ids_required`. `what`
/// names the kind of file in messages.
fn check_rows(path: &Path, rows: &[MotRow], what: &str, ids_required: bool) -> Result<()> {
    let bad = |message: String| Error::invalid(Location::file(path), message);
    for (i, r) in rows.iter().enumerate() {
        if r.frame == 0 {
            return Err(bad(format!(
                "{what} row {i} (id {}) has frame 0; MOTChallenge frames are 1-based",
                r.id
            )));
        }
        if let Some((name, v)) = non_finite(r) {
            return Err(bad(format!(
                "{what} row {i} (frame {}, id {}) has {name} = {}; every value must be finite",
                r.frame,
                r.id,
                fmt_found(v)
            )));
        }
        if ids_required && r.id < 0 {
            return Err(bad(format!(
                "{what} row {i} (frame {}) has id {}; track ids must be >= 0",
                r.frame, r.id
            )));
        }
    }
    Ok(())
}

/// [`check_rows`], then sorted by frame then id, with ids unique within a frame.
fn checked_sorted(path: &Path, rows: &[MotRow], what: &str) -> Result<Vec<MotRow>> {
    let bad = |message: String| Error::invalid(Location::file(path), message);
    check_rows(path, rows, what, true)?;
    let mut sorted = rows.to_vec();
    sorted.sort_by_key(|r| (r.frame, r.id));
    {
        for pair in sorted.windows(2) {
            if pair[0].frame == pair[1].frame && pair[0].id == pair[1].id {
                return Err(bad(format!(
                    "frame {} has id {} more than once; ids must be unique within a frame (TrackEval \
                     rejects such files)",
                    pair[0].frame, pair[0].id
                )));
            }
        }
    }
    Ok(sorted)
}

/// Writes tracker results (see [`write_results_with`]) with full precision.
pub fn write_results(path: &Path, rows: &[MotRow]) -> Result<()> {
    write_results_with(path, rows, &WriteOptions::default())
}

/// Writes a tracker result file TrackEval accepts: validated (frames >= 1, ids >= 0 and unique within a
/// frame, finite values), sorted by frame then id, 10 columns `frame,id,left,top,width,height,conf,class,-1,-1`
/// (column 8 the row's class: -1 except for per-class tracking), atomically. Nothing is written if a row is
/// invalid.
pub fn write_results_with(path: &Path, rows: &[MotRow], opts: &WriteOptions) -> Result<()> {
    let sorted = checked_sorted(path, rows, "result")?;
    write_atomic(path, |w| {
        write_rows10(w, &sorted, opts).map_err(|e| Error::io(path, e))
    })
}

/// [`write_results_with`] with an 11th column, `column[i]` for `rows[i]` (`kestrel track --ttc`'s `ttc_s`),
/// written with `opts.decimals`; NaN as `nan`, infinities as `inf` / `-inf`. Such files are for other
/// programs: kestrel's own readers take 6 to 10 columns and refuse them, saying so.
pub fn write_results_with_column(
    path: &Path,
    rows: &[MotRow],
    column: &[f64],
    opts: &WriteOptions,
) -> Result<()> {
    if column.len() != rows.len() {
        return Err(Error::invalid(
            Location::file(path),
            format!(
                "{} values for the 11th column of {} rows",
                column.len(),
                rows.len()
            ),
        ));
    }
    let sorted = checked_sorted(path, rows, "result")?;
    // The order `checked_sorted` gives (a stable sort by frame, then id), to take each row's value along.
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by_key(|&i| (rows[i].frame, rows[i].id));
    write_atomic(path, |w| {
        (|| -> std::io::Result<()> {
            for (r, &i) in sorted.iter().zip(&order) {
                put_leading(w, r, opts)?;
                write!(w, ",{},-1,-1,", r.class)?;
                put_special(w, column[i], opts.decimals)?;
                w.write_all(b"\n")?;
            }
            Ok(())
        })()
        .map_err(|e| Error::io(path, e))
    })
}

/// [`put`], with NaN and infinities spelled `nan`, `inf` and `-inf` (the text C's `strtod`, Python's
/// `float` and NumPy read back).
pub(crate) fn put_special(
    w: &mut dyn Write,
    v: f64,
    decimals: Option<usize>,
) -> std::io::Result<()> {
    if v.is_nan() {
        w.write_all(b"nan")
    } else if v.is_infinite() {
        w.write_all(if v > 0.0 { b"inf" } else { b"-inf" })
    } else {
        put(w, v, decimals)
    }
}

/// `frame,id,left,top,width,height,conf` of a row: the columns every MOTChallenge file starts with.
fn put_leading(w: &mut dyn Write, r: &MotRow, opts: &WriteOptions) -> std::io::Result<()> {
    let [l, t, bw, bh] = r.bbox.tlwh();
    write!(w, "{},{},", r.frame, r.id)?;
    for v in [l, t, bw, bh] {
        put(w, v, opts.decimals)?;
        w.write_all(b",")?;
    }
    put(w, r.conf, opts.conf_decimals)
}

fn write_rows10(w: &mut dyn Write, rows: &[MotRow], opts: &WriteOptions) -> std::io::Result<()> {
    for r in rows {
        put_leading(w, r, opts)?;
        // Column 8 is the class: -1 unless the tracker kept classes apart (`--per-class`).
        writeln!(w, ",{},-1,-1", r.class)?;
    }
    Ok(())
}

/// Writes a detection file: 10 columns `frame,-1,left,top,width,height,score,-1,-1,-1` (the id column is
/// written as the row's id, normally -1), sorted by frame (stable: a frame's rows keep their order),
/// atomically. Boxes and scores must be finite and frames >= 1.
pub fn write_detections(path: &Path, rows: &[MotRow], opts: &WriteOptions) -> Result<()> {
    check_rows(path, rows, "detection", false)?;
    // Stable: detections keep their input order within a frame.
    let mut sorted = rows.to_vec();
    sorted.sort_by_key(|r| r.frame);
    write_atomic(path, |w| {
        write_rows10(w, &sorted, opts).map_err(|e| Error::io(path, e))
    })
}

/// Writes a MOT16/17/20-style ground-truth file: 9 columns `frame,id,left,top,width,height,conf,class,
/// visibility`, validated like results (ids unique per frame), sorted by frame then id, atomically.
pub fn write_gt(path: &Path, rows: &[MotRow], opts: &WriteOptions) -> Result<()> {
    let sorted = checked_sorted(path, rows, "ground-truth")?;
    write_atomic(path, |w| {
        (|| -> std::io::Result<()> {
            for r in &sorted {
                put_leading(w, r, opts)?;
                write!(w, ",{},", r.class)?;
                put(w, r.visibility, None)?;
                w.write_all(b"\n")?;
            }
            Ok(())
        })()
        .map_err(|e| Error::io(path, e))
    })
}

/// Appends one result row per track of `frame` (id, box, score; class -1) to `out`.
///
/// ```
/// use kestrel::{BBox, Track, TrackState};
/// let t = Track { id: 4, bbox: BBox::from_tlwh(1.0, 2.0, 3.0, 4.0), score: 0.8, class: 0,
///                 state: TrackState::Tracked, age: 5, hits: 5, time_since_update: 0, det_index: None };
/// let mut rows = Vec::new();
/// kestrel::io::mot::tracks_to_rows(7, &[t], &mut rows);
/// assert_eq!((rows[0].frame, rows[0].id, rows[0].conf, rows[0].class), (7, 4, 0.8, -1));
/// ```
pub fn tracks_to_rows(frame: u32, tracks: &[Track], out: &mut Vec<MotRow>) {
    out.extend(
        tracks
            .iter()
            .map(|t| MotRow::result(frame, t.id as i64, t.bbox, t.score)),
    );
}

/// Appends one detection row (id -1) per detection of `frame` to `out`.
pub fn detections_to_rows(frame: u32, dets: &[Detection], out: &mut Vec<MotRow>) {
    out.extend(
        dets.iter()
            .map(|d| MotRow::result(frame, -1, d.bbox, d.score)),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("t.txt")
    }

    #[test]
    fn column_counts_6_to_10() {
        let rows = parse_rows(
            "1,2,3,4,5,6\n1,3,3,4,5,6,0.5\n1,4,3,4,5,6,1,7\n1,5,3,4,5,6,1,2,0.25\n1,6,3,4,5,6,1,-4.5,2.5,0\n",
            p(),
        )
        .unwrap();
        assert_eq!(rows[0].conf, -1.0);
        assert_eq!(rows[0].bbox, BBox::new(3.0, 4.0, 8.0, 10.0));
        assert_eq!(rows[1].conf, 0.5);
        assert_eq!(rows[2].class, 7);
        assert_eq!(rows[2].visibility, -1.0);
        assert_eq!((rows[3].class, rows[3].visibility), (2, 0.25));
        assert_eq!(rows[3].world, [-1.0; 3]);
        assert_eq!(rows[4].world, [-4.5, 2.5, 0.0]);
        assert_eq!((rows[4].class, rows[4].visibility), (-4, 2.5));
    }

    #[test]
    fn separators_blank_lines_crlf_trailing_comma() {
        let text = "\n1 2 3 4 5 6\r\n\t\n2\t3\t3.5\t4\t5\t6\t1\n3, 4, 1, 1, 1, 1, 1,\n";
        let rows = parse_rows(text, p()).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[1].bbox.x1, 3.5);
        assert_eq!(rows[2].conf, 1.0);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse_rows("1,1,1,1,1,1\n1,1,x,1,1,1\n", p()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.txt:2: field `bb_left`: expected a finite number, found \"x\""
        );
        let e = parse_rows("\n1,1,1,1,1\n", p()).unwrap_err().to_string();
        assert!(e.starts_with("t.txt:2: expected 6 to 10 fields"), "{e}");
        assert!(e.ends_with("found 5"), "{e}");
        let e = parse_rows("0,1,1,1,1,1\n", p()).unwrap_err().to_string();
        assert!(
            e.contains("field `frame`: expected a 1-based frame number"),
            "{e}"
        );
        let e = parse_rows("1,1,1,1,nan,1\n", p()).unwrap_err().to_string();
        assert_eq!(
            e,
            "t.txt:1: field `bb_width`: expected a finite number, found \"nan\""
        );
        let e = parse_rows("1,1.5,1,1,1,1\n", p()).unwrap_err().to_string();
        assert_eq!(e, "t.txt:1: field `id`: expected an integer, found \"1.5\"");
    }

    #[test]
    fn detections_grouped_in_file_order() {
        let text = "2,-1,0,0,1,1,0.1\n1,-1,0,0,2,2,0.2\n2,-1,0,0,3,3,0.3\n5,-1,0,0,4,4,0.4\n";
        let d = parse_detections(text, p(), &DetOptions::default()).unwrap();
        assert_eq!(d.frames(), 1..=5);
        let s: Vec<f64> = d.get(2).iter().map(|x| x.score).collect();
        assert_eq!(s, [0.1, 0.3]);
        assert!(d.get(3).is_empty() && d.get(0).is_empty() && d.get(6).is_empty());
        assert_eq!(d.len(), 4);
        assert_eq!(d.iter().count(), 5);
    }

    #[test]
    fn frames_far_apart_are_indexed_sparsely() {
        // Found by fuzzing: the index held an entry per frame of the span (800 MB for a two-line file
        // naming frames 1 and 50000000).
        let text = "40000000,-1,0,0,2,2,0.2\n1,-1,0,0,1,1,0.1\n1,-1,0,0,3,3,0.3\n";
        let d = parse_detections(text, p(), &DetOptions::default()).unwrap();
        assert_eq!(d.frames(), 1..=40_000_000);
        assert_eq!((d.with_dets.len(), d.offsets.len()), (2, 3));
        let s: Vec<f64> = d.get(1).iter().map(|x| x.score).collect();
        assert_eq!(s, [0.1, 0.3]);
        assert!(d.get(2).is_empty() && d.get(39_999_999).is_empty());
        assert_eq!(d.get(40_000_000)[0].score, 0.2);
    }

    #[test]
    fn invalid_detections_error_or_skip() {
        let text = "1,-1,0,0,1,1,0.5\n1,-1,0,0,-1,1,0.5\n2,-1,0,0,1,0,0.5\n2,-1,nan,0,1,1,0.5\n3,-1,0,0,1,1,inf\n";
        let e = parse_detections(text, p(), &DetOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.txt:2: field `bb_width`: expected a width > 0, found \"-1\""
        );
        let opts = DetOptions {
            skip_invalid: true,
            min_score: None,
        };
        let d = parse_detections(text, p(), &opts).unwrap();
        assert_eq!((d.len(), d.skipped()), (1, 4));
        let opts = DetOptions {
            skip_invalid: true,
            min_score: Some(0.6),
        };
        let d = parse_detections(text, p(), &opts).unwrap();
        assert_eq!((d.len(), d.skipped(), d.below_min_score()), (0, 4, 1));
        assert!(d.frames().is_empty());
    }

    #[test]
    fn results_validated() {
        let dir = std::env::temp_dir().join(format!("kestrel-mot-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("r.txt");
        let b = BBox::from_tlwh(1.0, 2.0, 3.0, 4.0);
        let dup = [MotRow::result(3, 1, b, 1.0), MotRow::result(3, 1, b, 1.0)];
        let e = write_results(&out, &dup).unwrap_err().to_string();
        assert!(e.contains("frame 3 has id 1 more than once"), "{e}");
        assert!(!out.exists());
        let e = write_results(&out, &[MotRow::result(0, 1, b, 1.0)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("has frame 0; MOTChallenge frames are 1-based"),
            "{e}"
        );
        let nan = MotRow::result(1, 1, BBox::from_tlwh(f64::NAN, 2.0, 3.0, 4.0), 1.0);
        let e = write_results(&out, &[nan]).unwrap_err().to_string();
        assert!(e.contains("bb_left = NaN"), "{e}");
        assert!(!out.exists());
        let rows = [
            MotRow::result(2, 1, BBox::from_tlwh(0.125, 1.0 / 3.0, 3.0, 4.0), 0.987654),
            MotRow::result(1, 9, b, 1.0),
        ];
        let opts = WriteOptions {
            decimals: Some(2),
            conf_decimals: Some(2),
        };
        write_results_with(&out, &rows, &opts).unwrap();
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            "1,9,1.00,2.00,3.00,4.00,1.00,-1,-1,-1\n2,1,0.12,0.33,3.00,4.00,0.99,-1,-1,-1\n"
        );
        write_results(&out, &rows).unwrap();
        let back = read_rows(&out).unwrap();
        assert_eq!(back[1].bbox.tlwh(), rows[0].bbox.tlwh());
        assert_eq!(back[1].conf, rows[0].conf);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

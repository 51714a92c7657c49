//! KITTI tracking: labels and tracker results, PointRCNN detections, the evaluation seqmap.
//!
//! **Labels / results** (`label_02/00NN.txt`, one file per sequence): space-separated, 17 columns, an
//! 18th `score` in tracker results:
//!
//! | # | name | meaning |
//! |---|---|---|
//! | 1 | `frame` | **0-based** frame number (image `image_02/00NN/%06d.png`) |
//! | 2 | `track_id` | track id; -1 for `DontCare` regions |
//! | 3 | `type` | `Car`, `Van`, `Truck`, `Pedestrian`, `Person` (`Person_sitting` in the detection benchmark), `Cyclist`, `Tram`, `Misc`, `DontCare` |
//! | 4 | `truncated` | 0, 1, 2 in tracking labels (a fraction in detection labels); -1 for DontCare |
//! | 5 | `occluded` | 0 visible, 1 partly, 2 largely, 3 unknown; -1 for DontCare |
//! | 6 | `alpha` | observation angle, radians (-10 when unknown) |
//! | 7-10 | `bbox_left`, `bbox_top`, `bbox_right`, `bbox_bottom` | 2D box, pixel corners (0-based) |
//! | 11-13 | `height`, `width`, `length` | 3D size, metres (-1000 when unknown) |
//! | 14-16 | `x`, `y`, `z` | 3D location in camera coordinates, metres |
//! | 17 | `rotation_y` | yaw around the camera's y axis, radians |
//! | 18 | `score` | tracker confidence (results only) |
//!
//! **PointRCNN detections** (AB3DMOT's `pointrcnn_<Class>_val/00NN.txt`): 15 comma-separated columns
//! `frame, type, x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha`, `type` 1 = Pedestrian, 2 = Car,
//! 3 = Cyclist, 0-based frames, score an unbounded logit-like value.
//!
//! ```
//! use kestrel::io::kitti::parse_kitti;
//! use std::path::Path;
//! let text = "0 0 Van 0 0 -1.79 296.7 161.7 455.2 292.3 2.0 1.82 4.43 -4.55 1.85 13.41 -2.11\n";
//! let rows = parse_kitti(text, Path::new("0000.txt")).unwrap();
//! assert_eq!((rows[0].frame, rows[0].id, rows[0].class.as_str()), (0, 0, "Van"));
//! assert_eq!(rows[0].bbox.xyxy(), [296.7, 161.7, 455.2, 292.3]);
//! assert_eq!(rows[0].score, None);
//! ```

use crate::error::{Error, Location, Result};
use crate::geometry::BBox;
use crate::io::atomic::write_atomic;
use crate::io::mot::WriteOptions;
use crate::io::text::{LineCtx, MAX_FIELDS, is_blank, numbered_lines, read_text, split_fields};
use crate::types::Detection;
use std::io::Write;
use std::path::Path;

/// Column names of the label / result format, for error messages.
const NAMES: [&str; 18] = [
    "frame",
    "track_id",
    "type",
    "truncated",
    "occluded",
    "alpha",
    "bbox_left",
    "bbox_top",
    "bbox_right",
    "bbox_bottom",
    "height",
    "width",
    "length",
    "x",
    "y",
    "z",
    "rotation_y",
    "score",
];

/// One row of a KITTI tracking label or result file.
#[derive(Debug, Clone, PartialEq)]
pub struct KittiRow {
    /// 0-based frame number.
    pub frame: u32,
    /// Track id (-1 for `DontCare`).
    pub id: i64,
    /// Object type as written (`Car`, `Pedestrian`, `DontCare`, ...).
    pub class: String,
    /// Truncation (0, 1, 2 in tracking labels; -1 for DontCare).
    pub truncated: f64,
    /// Occlusion state (0..3; -1 for DontCare).
    pub occluded: i32,
    /// Observation angle in radians.
    pub alpha: f64,
    /// 2D box, corners in pixels.
    pub bbox: BBox,
    /// 3D dimensions `[height, width, length]` in metres.
    pub dims: [f64; 3],
    /// 3D location `[x, y, z]` in camera coordinates, metres.
    pub location: [f64; 3],
    /// Yaw around the camera y axis, radians.
    pub rotation_y: f64,
    /// Tracker confidence (the 18th column of result files).
    pub score: Option<f64>,
}

impl KittiRow {
    /// A 2D tracking result row: KITTI's "unknown" values for everything 3D (`alpha` -10, dimensions -1,
    /// location -1000, `rotation_y` -10, as its DontCare rows), truncation and occlusion 0.
    ///
    /// ```
    /// use kestrel::io::kitti::KittiRow;
    /// use kestrel::BBox;
    /// let r = KittiRow::from_2d(0, 3, "Car", BBox::new(10.0, 20.0, 110.0, 80.0), 0.9);
    /// assert_eq!((r.dims, r.location, r.score), ([-1.0; 3], [-1000.0; 3], Some(0.9)));
    /// ```
    pub fn from_2d(frame: u32, id: i64, class: &str, bbox: BBox, score: f64) -> KittiRow {
        KittiRow {
            frame,
            id,
            class: class.to_string(),
            truncated: 0.0,
            occluded: 0,
            alpha: -10.0,
            bbox,
            dims: [-1.0; 3],
            location: [-1000.0; 3],
            rotation_y: -10.0,
            score: Some(score),
        }
    }

    /// Whether this row marks a `DontCare` region.
    pub fn is_dont_care(&self) -> bool {
        self.class.eq_ignore_ascii_case("DontCare")
    }
}

fn check_box(ctx: LineCtx, f: &[&str], at: usize, b: &BBox) -> Result<()> {
    if b.x2 < b.x1 {
        return Err(ctx.err(NAMES[at + 2], "a right edge >= bbox_left", f[at + 2]));
    }
    if b.y2 < b.y1 {
        return Err(ctx.err(NAMES[at + 3], "a bottom edge >= bbox_top", f[at + 3]));
    }
    Ok(())
}

fn parse_kitti_line(line: &str, ctx: LineCtx) -> Result<KittiRow> {
    let mut f = [""; MAX_FIELDS];
    let n = split_fields(line, &mut f);
    if n != 17 && n != 18 {
        return Err(ctx.invalid(format!(
            "expected 17 fields (frame track_id type truncated occluded alpha bbox_left bbox_top \
             bbox_right bbox_bottom height width length x y z rotation_y) or 18 with score, found {n}{}{}",
            if n > MAX_FIELDS { " or more" } else { "" },
            if n == 19 {
                " (a 19th column is the ttc_s of `kestrel track --ttc`: track without --ttc for files \
                 that eval and refine read)"
            } else {
                ""
            }
        )));
    }
    let num = |i: usize| ctx.finite(NAMES[i], f[i]);
    let frame = ctx.int_in(
        NAMES[0],
        f[0],
        0,
        u32::MAX as i64,
        "a 0-based frame number (an integer >= 0)",
    )? as u32;
    let id = ctx.int(NAMES[1], f[1])?;
    let class = f[2];
    // An empty type comes from a comma-separated row with an empty field (`1,2,,0,...`).
    if class.is_empty() || class.parse::<f64>().is_ok() {
        return Err(ctx.err(
            NAMES[2],
            "an object type name (Car, Pedestrian, DontCare, ...)",
            class,
        ));
    }
    let bbox = BBox::new(num(6)?, num(7)?, num(8)?, num(9)?);
    check_box(ctx, &f, 6, &bbox)?;
    Ok(KittiRow {
        frame,
        id,
        class: class.to_string(),
        truncated: num(3)?,
        occluded: ctx.int_in(NAMES[4], f[4], -1, 3, "an occlusion state -1, 0, 1, 2 or 3")? as i32,
        alpha: num(5)?,
        bbox,
        dims: [num(10)?, num(11)?, num(12)?],
        location: [num(13)?, num(14)?, num(15)?],
        rotation_y: num(16)?,
        score: if n == 18 { Some(num(17)?) } else { None },
    })
}

/// Parses KITTI tracking label / result rows (file order); `path` names the source in errors.
pub fn parse_kitti(text: &str, path: &Path) -> Result<Vec<KittiRow>> {
    let mut rows = Vec::with_capacity(text.len() / 100 + 1);
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            continue;
        }
        rows.push(parse_kitti_line(
            line,
            LineCtx {
                path,
                line: line_no,
            },
        )?);
    }
    Ok(rows)
}

/// Reads a KITTI tracking label or result file (17 or 18 columns, rows in file order).
pub fn read_kitti(path: &Path) -> Result<Vec<KittiRow>> {
    let text = read_text(path)?;
    parse_kitti(&text, path)
}

/// Writes KITTI tracking results with full precision (see [`write_kitti_with`]).
pub fn write_kitti(path: &Path, rows: &[KittiRow]) -> Result<()> {
    write_kitti_with(path, rows, &WriteOptions::default())
}

/// Writes KITTI tracking rows, space-separated, 17 columns or 18 where a row has a score, sorted by frame
/// (stable), atomically. Checked first: finite values, a type name without white space, ids unique
/// within a frame (except -1).
pub fn write_kitti_with(path: &Path, rows: &[KittiRow], opts: &WriteOptions) -> Result<()> {
    write_kitti_rows(path, rows, None, opts)
}

/// [`write_kitti_with`] with one more column after the score, `column[i]` for `rows[i]` (`kestrel track
/// --ttc`'s `ttc_s`), with `opts.decimals`; NaN as `nan`, infinities as `inf` / `-inf`. Every row needs
/// a score (so the column is the 19th). kestrel's own readers take 17 or 18 columns and refuse such
/// files, saying so.
pub fn write_kitti_with_column(
    path: &Path,
    rows: &[KittiRow],
    column: &[f64],
    opts: &WriteOptions,
) -> Result<()> {
    let bad = |message: String| Error::invalid(Location::file(path), message);
    if column.len() != rows.len() {
        return Err(bad(format!(
            "{} values for the extra column of {} rows",
            column.len(),
            rows.len()
        )));
    }
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.score.is_none()) {
        return Err(bad(format!(
            "row {i} (frame {}, id {}) has no score: the extra column follows the score",
            r.frame, r.id
        )));
    }
    write_kitti_rows(path, rows, Some(column), opts)
}

fn write_kitti_rows(
    path: &Path,
    rows: &[KittiRow],
    column: Option<&[f64]>,
    opts: &WriteOptions,
) -> Result<()> {
    let bad = |message: String| Error::invalid(Location::file(path), message);
    for (i, r) in rows.iter().enumerate() {
        if r.class.is_empty() || r.class.contains(char::is_whitespace) {
            return Err(bad(format!(
                "row {i} (frame {}) has type {:?}; expected a name without spaces",
                r.frame, r.class
            )));
        }
        let values = [
            r.truncated,
            r.alpha,
            r.bbox.x1,
            r.bbox.y1,
            r.bbox.x2,
            r.bbox.y2,
            r.dims[0],
            r.dims[1],
            r.dims[2],
            r.location[0],
            r.location[1],
            r.location[2],
            r.rotation_y,
            r.score.unwrap_or(0.0),
        ];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(bad(format!(
                "row {i} (frame {}, id {}) has a NaN or infinite value",
                r.frame, r.id
            )));
        }
    }
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by_key(|&i| rows[i].frame);
    let mut seen: Vec<(u32, i64)> = rows
        .iter()
        .filter(|r| r.id >= 0)
        .map(|r| (r.frame, r.id))
        .collect();
    seen.sort_unstable();
    if let Some(w) = seen.windows(2).find(|w| w[0] == w[1]) {
        return Err(bad(format!(
            "frame {} has track id {} more than once",
            w[0].0, w[0].1
        )));
    }
    let d = opts.decimals;
    let put = |w: &mut dyn Write, v: f64| -> std::io::Result<()> {
        match d {
            Some(d) => write!(w, " {v:.d$}"),
            None => write!(w, " {v}"),
        }
    };
    write_atomic(path, |w| {
        (|| -> std::io::Result<()> {
            for &i in &order {
                let r = &rows[i];
                write!(w, "{} {} {}", r.frame, r.id, r.class)?;
                put(w, r.truncated)?;
                write!(w, " {}", r.occluded)?;
                for v in [r.alpha, r.bbox.x1, r.bbox.y1, r.bbox.x2, r.bbox.y2] {
                    put(w, v)?;
                }
                for v in r.dims.iter().chain(&r.location) {
                    put(w, *v)?;
                }
                put(w, r.rotation_y)?;
                if let Some(s) = r.score {
                    match opts.conf_decimals {
                        Some(d) => write!(w, " {s:.d$}")?,
                        None => write!(w, " {s}")?,
                    }
                }
                if let Some(c) = column {
                    w.write_all(b" ")?;
                    crate::io::mot::put_special(w, c[i], d)?;
                }
                w.write_all(b"\n")?;
            }
            Ok(())
        })()
        .map_err(|e| Error::io(path, e))
    })
}

/// Column names of the PointRCNN detection format, for error messages.
const DET_NAMES: [&str; 15] = [
    "frame",
    "type",
    "x1",
    "y1",
    "x2",
    "y2",
    "score",
    "height",
    "width",
    "length",
    "x",
    "y",
    "z",
    "rotation_y",
    "alpha",
];

/// One PointRCNN detection (AB3DMOT's KITTI detection files).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KittiDetection {
    /// 0-based frame number.
    pub frame: u32,
    /// Class code: 1 Pedestrian, 2 Car, 3 Cyclist.
    pub class: i32,
    /// 2D box, corners in pixels.
    pub bbox: BBox,
    /// Detector score (unbounded).
    pub score: f64,
    /// `[height, width, length]`, metres.
    pub dims: [f64; 3],
    /// `[x, y, z]` in camera coordinates, metres.
    pub location: [f64; 3],
    /// Yaw, radians.
    pub rotation_y: f64,
    /// Observation angle, radians.
    pub alpha: f64,
}

impl KittiDetection {
    /// The class name of the code (`Pedestrian`, `Car`, `Cyclist`), or `None` for another code.
    pub fn class_name(&self) -> Option<&'static str> {
        match self.class {
            1 => Some("Pedestrian"),
            2 => Some("Car"),
            3 => Some("Cyclist"),
            _ => None,
        }
    }

    /// The 2D part as a [`Detection`] (class = the PointRCNN code).
    pub fn to_detection(&self) -> Detection {
        Detection::with_class(self.bbox, self.score, self.class)
    }
}

/// Parses PointRCNN detection rows (see [`read_kitti_detections`]).
pub fn parse_kitti_detections(text: &str, path: &Path) -> Result<Vec<KittiDetection>> {
    let mut out = Vec::with_capacity(text.len() / 100 + 1);
    let mut f = [""; MAX_FIELDS];
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            continue;
        }
        let ctx = LineCtx {
            path,
            line: line_no,
        };
        let n = split_fields(line, &mut f);
        if n != 15 {
            return Err(ctx.invalid(format!(
                "expected 15 fields (frame, type, x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha), \
                 found {n}{}",
                if n > MAX_FIELDS { " or more" } else { "" }
            )));
        }
        let num = |i: usize| ctx.finite(DET_NAMES[i], f[i]);
        let bbox = BBox::new(num(2)?, num(3)?, num(4)?, num(5)?);
        if bbox.x2 < bbox.x1 {
            return Err(ctx.err("x2", "a right edge >= x1", f[4]));
        }
        if bbox.y2 < bbox.y1 {
            return Err(ctx.err("y2", "a bottom edge >= y1", f[5]));
        }
        out.push(KittiDetection {
            frame: ctx.int_in(
                "frame",
                f[0],
                0,
                u32::MAX as i64,
                "a 0-based frame number (an integer >= 0)",
            )? as u32,
            class: ctx.int_in(
                "type",
                f[1],
                i32::MIN as i64,
                i32::MAX as i64,
                "an integer class code",
            )? as i32,
            bbox,
            score: num(6)?,
            dims: [num(7)?, num(8)?, num(9)?],
            location: [num(10)?, num(11)?, num(12)?],
            rotation_y: num(13)?,
            alpha: num(14)?,
        });
    }
    Ok(out)
}

/// Reads a PointRCNN detection file: 15 comma-separated columns, 0-based frames, file order.
pub fn read_kitti_detections(path: &Path) -> Result<Vec<KittiDetection>> {
    let text = read_text(path)?;
    parse_kitti_detections(&text, path)
}

/// One line of a KITTI evaluation seqmap (`evaluate_tracking.seqmap.val`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KittiSeqmapEntry {
    /// Sequence name, `%04d` (`0001`).
    pub name: String,
    /// First frame evaluated (0-based).
    pub first_frame: u32,
    /// Last frame evaluated, inclusive (the devkit counts `last - first + 1` frames).
    pub last_frame: u32,
}

/// Reads a KITTI seqmap: `seq empty first_frame last_frame` per line (white-space separated).
pub fn read_kitti_seqmap(path: &Path) -> Result<Vec<KittiSeqmapEntry>> {
    let text = read_text(path)?;
    parse_kitti_seqmap(&text, path)
}

/// [`read_kitti_seqmap`] on text already read; `path` names the source in errors.
pub fn parse_kitti_seqmap(text: &str, path: &Path) -> Result<Vec<KittiSeqmapEntry>> {
    let mut out = Vec::new();
    let mut f = [""; MAX_FIELDS];
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            continue;
        }
        let ctx = LineCtx {
            path,
            line: line_no,
        };
        let n = split_fields(line, &mut f);
        if n != 4 {
            return Err(ctx.invalid(format!(
                "expected 4 fields (seq empty first_frame last_frame), found {n}"
            )));
        }
        let seq = ctx.int_in("seq", f[0], 0, 9999, "a sequence number 0..9999")?;
        let first = ctx.int_in(
            "first_frame",
            f[2],
            0,
            u32::MAX as i64,
            "a frame number >= 0",
        )? as u32;
        let last = ctx.int_in(
            "last_frame",
            f[3],
            first as i64,
            super::MAX_FRAMES as i64 - 1,
            "a frame number >= first_frame and below 50000000",
        )?;
        out.push(KittiSeqmapEntry {
            name: format!("{seq:04}"),
            first_frame: first,
            last_frame: last as u32,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_columns() {
        let p = Path::new("k.txt");
        let good =
            "0 -1 DontCare -1 -1 -10 219.31 188.49 245.5 218.56 -1000 -1000 -1000 -10 -1 -1 -1";
        assert!(parse_kitti(good, p).unwrap()[0].is_dont_care());
        let e = parse_kitti(&format!("\n{good} 0.5 7"), p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("k.txt:2: expected 17 fields"), "{e}");
        assert!(
            e.contains("found 19 (a 19th column is the ttc_s of `kestrel track --ttc`"),
            "{e}"
        );
        let e = parse_kitti(&good.replace("219.31", "abc"), p)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "k.txt:1: field `bbox_left`: expected a finite number, found \"abc\""
        );
        let e = parse_kitti(&good.replacen("0 ", "-1 ", 1), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("field `frame`: expected a 0-based frame number"),
            "{e}"
        );
        let e = parse_kitti(&good.replace("245.5", "100"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("field `bbox_right`: expected a right edge >= bbox_left"),
            "{e}"
        );
    }

    #[test]
    fn detection_rows() {
        let p = Path::new("d.txt");
        let d = parse_kitti_detections(
            "0,2,298.3125,165.1800,458.2292,293.4391,8.2981,1.9605,1.8137,4.7549,-4.5720,1.8435,13.5308,-2.1125,-1.7867\n",
            p,
        )
        .unwrap();
        assert_eq!(d[0].class_name(), Some("Car"));
        assert_eq!(d[0].score, 8.2981);
        assert_eq!(
            d[0].to_detection().bbox.xyxy(),
            [298.3125, 165.18, 458.2292, 293.4391]
        );
        let e = parse_kitti_detections("0,2,1,1,2,2,0.5\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("d.txt:1: expected 15 fields"), "{e}");
    }
}

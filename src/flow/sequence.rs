//! Following points through a sequence of frames (what `kestrel flow` does), and the point / result CSV
//! formats.

use super::Point2;
use super::gray::{GrayImage, rgb_to_gray};
use super::lk::{LkParams, LkResult, LkWorkspace, track_points};
use super::pyramid::Pyramid;
use crate::error::{Error, Location, Result};
use std::path::Path;

/// Decodes an image file (any format `io::frames` reads) and converts it to gray with [`rgb_to_gray`]
/// (gray files come back unchanged: BT.601 of `(v, v, v)` is `v`).
pub fn load_frame(path: &Path, out: &mut GrayImage) -> Result<()> {
    let rgb = crate::io::frames::load_rgb(path)?;
    rgb_to_gray(&rgb, out);
    Ok(())
}

/// Reads points from a CSV file: one `x,y` per line (0-based pixel coordinates, pixel centres at integers),
/// an optional header line `x,y`, blank lines and `#` comments ignored, extra columns ignored.
pub fn read_points_csv(path: &Path) -> Result<Vec<Point2>> {
    // The text readers' conversion: a non-UTF-8 byte is an error naming its line.
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_points_csv(&crate::io::text_from_bytes(bytes, path)?, path)
}

/// [`read_points_csv`] on text already read; `path` names the source in errors.
pub fn parse_points_csv(text: &str, path: &Path) -> Result<Vec<Point2>> {
    let mut out = Vec::new();
    // A UTF-8 byte-order mark (spreadsheet exports) is not part of the first field.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut fields = t.split(',').map(str::trim);
        let fx = fields.next().unwrap_or("");
        let fy = fields.next();
        if out.is_empty() && fx.eq_ignore_ascii_case("x") {
            continue; // header
        }
        let parse = |name: &str, v: Option<&str>| -> Result<f32> {
            let v = v.unwrap_or("");
            match v.parse::<f32>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(Error::parse(path, line_no, name, "a finite number", v)),
            }
        };
        let x = parse("x", Some(fx))?;
        let y = parse("y", fy)?;
        out.push(Point2::new(x, y));
    }
    if out.is_empty() {
        return Err(Error::invalid(
            Location::file(path),
            "no points: expected lines `x,y`",
        ));
    }
    Ok(out)
}

/// One output row of `kestrel flow`: point `point` (0-based, in input order) in frame `frame` (1-based).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowRow {
    /// 1-based frame number (frames in name order).
    pub frame: u32,
    /// 0-based point index.
    pub point: usize,
    /// Position (for lost points: the last estimate).
    pub x: f32,
    /// Position (for lost points: the last estimate).
    pub y: f32,
    /// Still tracked.
    pub status: bool,
    /// LK error of this step (0 once lost).
    pub err: f32,
}

/// Writes rows as CSV `frame,point,x,y,status,err` (header first), atomically.
pub fn write_flow_csv(path: &Path, rows: &[FlowRow]) -> Result<()> {
    crate::io::atomic::write_atomic(path, |w| {
        let io = |e| Error::io(path, e);
        writeln!(w, "frame,point,x,y,status,err").map_err(io)?;
        for r in rows {
            writeln!(
                w,
                "{},{},{:.6},{:.6},{},{:.6}",
                r.frame, r.point, r.x, r.y, r.status as u8, r.err
            )
            .map_err(io)?;
        }
        Ok(())
    })
}

/// Follows a fixed set of points from frame to frame. Each frame's pyramid is built once and reused as the
/// previous pyramid of the next step; a point once lost stays lost (its last estimate is kept).
#[derive(Debug)]
pub struct SequenceTracker {
    params: LkParams,
    prev: Pyramid,
    next: Pyramid,
    ws: LkWorkspace,
    points: Vec<Point2>,
    alive: Vec<bool>,
    active_idx: Vec<usize>,
    active_pts: Vec<Point2>,
    results: Vec<LkResult>,
}

impl SequenceTracker {
    /// Starts from `points` in `first`.
    pub fn new(params: LkParams, first: &GrayImage, points: Vec<Point2>) -> Self {
        let mut prev = Pyramid::new();
        prev.build(first, params.max_level);
        let n = points.len();
        SequenceTracker {
            params,
            prev,
            next: Pyramid::new(),
            ws: LkWorkspace::default(),
            points,
            alive: vec![true; n],
            active_idx: Vec::with_capacity(n),
            active_pts: Vec::with_capacity(n),
            results: Vec::with_capacity(n),
        }
    }

    /// Tracks the points into `frame`; `out[i]` is point `i`'s state after the step (lost points: found
    /// false, err 0, last position).
    pub fn step(&mut self, frame: &GrayImage, out: &mut Vec<LkResult>) {
        self.next.build(frame, self.params.max_level);
        self.active_idx.clear();
        self.active_pts.clear();
        for (i, (&p, &a)) in self.points.iter().zip(&self.alive).enumerate() {
            if a {
                self.active_idx.push(i);
                self.active_pts.push(p);
            }
        }
        track_points(
            &self.prev,
            &self.next,
            &self.active_pts,
            &self.params,
            &mut self.ws,
            &mut self.results,
        );
        out.clear();
        out.extend(self.points.iter().map(|&p| LkResult {
            point: p,
            found: false,
            err: 0.0,
        }));
        for (&i, r) in self.active_idx.iter().zip(&self.results) {
            out[i] = *r;
            self.points[i] = r.point;
            self.alive[i] = r.found;
        }
        std::mem::swap(&mut self.prev, &mut self.next);
    }

    /// Current positions.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_csv_header_and_errors() {
        let p = Path::new("pts.csv");
        let pts = parse_points_csv("x,y\n1.5, 2\n\n# c\n3,4,extra\n", p).unwrap();
        assert_eq!(pts, vec![Point2::new(1.5, 2.0), Point2::new(3.0, 4.0)]);
        let e = parse_points_csv("1,2\n3,abc\n", p).unwrap_err().to_string();
        assert!(e.contains("pts.csv:2") && e.contains("`y`"), "{e}");
        let e = parse_points_csv("1\n", p).unwrap_err().to_string();
        assert!(e.contains("pts.csv:1") && e.contains("`y`"), "{e}");
        assert!(parse_points_csv("x,y\n", p).is_err());
        // A byte-order mark before the header, as spreadsheets write it.
        let pts = parse_points_csv("\u{feff}x,y\n5,6\n", p).unwrap();
        assert_eq!(pts, vec![Point2::new(5.0, 6.0)]);
    }
}

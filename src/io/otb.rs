//! OTB single-object ground truth (`groundtruth_rect.txt`) and single-object results.
//!
//! One line per frame, line `i` (1-based) for image `img/%04d.jpg` `i`: `x, y, w, h` — top-left corner
//! and size in pixels, OTB's 1-based pixel coordinates (kept as written; no shift is applied).
//! Separators differ between sequences of the OTB-100 download: commas, tabs or spaces, all accepted.
//! Blank lines are skipped (a trailing one is common); since lines map to frames, a blank line *between*
//! boxes is an error.
//!
//! ```
//! use kestrel::io::otb::parse_otb;
//! use std::path::Path;
//! let boxes = parse_otb("227\t207\t122\t99\r\n240,209,123,99\r\n", Path::new("groundtruth_rect.txt")).unwrap();
//! assert_eq!(boxes[1].tlwh(), [240.0, 209.0, 123.0, 99.0]);
//! ```

use crate::error::{Error, Location, Result};
use crate::geometry::BBox;
use crate::io::atomic::write_atomic;
use crate::io::text::{LineCtx, MAX_FIELDS, is_blank, numbered_lines, read_text, split_fields};
use std::path::Path;

const NAMES: [&str; 4] = ["x", "y", "w", "h"];

/// Parses OTB boxes (see the module documentation); `path` names the source in errors.
pub fn parse_otb(text: &str, path: &Path) -> Result<Vec<BBox>> {
    let mut boxes = Vec::with_capacity(text.len() / 16 + 1);
    let mut f = [""; MAX_FIELDS];
    let mut blank_at: Option<usize> = None;
    for (line_no, line) in numbered_lines(text) {
        if is_blank(line) {
            blank_at.get_or_insert(line_no);
            continue;
        }
        let ctx = LineCtx {
            path,
            line: line_no,
        };
        if let Some(b) = blank_at {
            return Err(Error::invalid(
                Location::line(path, b),
                "blank line between boxes; every line of an OTB file is one frame",
            ));
        }
        let n = split_fields(line, &mut f);
        if n != 4 {
            return Err(ctx.invalid(format!(
                "expected 4 fields (x, y, w, h) separated by commas, tabs or spaces, found {n}{}",
                if n > MAX_FIELDS { " or more" } else { "" }
            )));
        }
        let mut v = [0.0; 4];
        for i in 0..4 {
            v[i] = ctx.finite(NAMES[i], f[i])?;
        }
        for i in 2..4 {
            if v[i] < 0.0 {
                return Err(ctx.err(NAMES[i], "a size >= 0", f[i]));
            }
        }
        boxes.push(BBox::from_tlwh(v[0], v[1], v[2], v[3]));
    }
    Ok(boxes)
}

/// Reads an OTB `groundtruth_rect.txt` (or a single-object result file in the same format).
pub fn read_otb(path: &Path) -> Result<Vec<BBox>> {
    let text = read_text(path)?;
    parse_otb(&text, path)
}

/// Writes one `x,y,w,h` line per box (comma-separated, shortest round-trip numbers), atomically.
/// Values must be finite.
pub fn write_otb(path: &Path, boxes: &[BBox]) -> Result<()> {
    if let Some(i) = boxes
        .iter()
        .position(|b| !b.xyxy().iter().all(|v| v.is_finite()))
    {
        return Err(Error::invalid(
            Location::file(path),
            format!("box {i} (frame {}) has a NaN or infinite coordinate", i + 1),
        ));
    }
    write_atomic(path, |w| {
        (|| -> std::io::Result<()> {
            for b in boxes {
                let [x, y, bw, bh] = b.tlwh();
                writeln!(w, "{x},{y},{bw},{bh}")?;
            }
            Ok(())
        })()
        .map_err(|e| Error::io(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separators_and_errors() {
        let p = Path::new("g.txt");
        let b = parse_otb("1 2 3 4\n5,6,7,8\n9\t10\t11\t12\n\n", p).unwrap();
        assert_eq!(b.len(), 3);
        let e = parse_otb("1,2,3\n", p).unwrap_err().to_string();
        assert_eq!(
            e,
            "g.txt:1: expected 4 fields (x, y, w, h) separated by commas, tabs or spaces, found 3"
        );
        let e = parse_otb("1,2,3,4\n\n1,2,3,4\n", p)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "g.txt:2: blank line between boxes; every line of an OTB file is one frame"
        );
        let e = parse_otb("1,2,-3,4\n", p).unwrap_err().to_string();
        assert_eq!(e, "g.txt:1: field `w`: expected a size >= 0, found \"-3\"");
    }
}

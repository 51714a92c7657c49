//! DeepSORT's detection files: one NumPy `.npy` per sequence, one row per detection, the 10 MOTChallenge
//! detection columns (`frame, -1, bb_left, bb_top, bb_width, bb_height, conf, -1, -1, -1`) followed by the
//! detection's appearance feature, as nwojke/deep_sort's `tools/generate_detections.py` writes them and its
//! `deep_sort_app.py` reads them.
//!
//! The file is a 2-D float32 or float64 array (`np.save` of `N x (10 + D)` values, C or Fortran order, either
//! byte order); the header is parsed by the `npyz` crate. Every detection comes back with its feature in
//! [`Detection::embedding`] as stored (DeepSORT's files hold the embedder's raw output, not normalised: each
//! appearance tracker normalises as its original does), its box and score from columns 2..7 and class -1.
//!
//! Nothing is dropped silently: a file that is not such an array, a feature that is not finite, a box the
//! MOTChallenge reader would refuse, or a feature width other than the one a re-identification model gives
//! is an error naming the file, the row (0-based, as `arr[row]` indexes it) and what was expected.
//!
//! ```no_run
//! use kestrel::io::npy::{NpyOptions, read_npy_detections};
//! use std::path::Path;
//! let file = read_npy_detections(Path::new("vtest100_yolox_osnet.npy"), &NpyOptions::default()).unwrap();
//! assert_eq!(file.feature_dim, 512);
//! let first = &file.dets.get(1)[0];
//! assert_eq!(first.embedding.as_ref().unwrap().len(), 512);
//! ```

use super::mot::{FrameDets, MotRow, det_problem};
use crate::error::{Error, Location, Result};
use crate::geometry::BBox;
use crate::types::Detection;
use npyz::{DType, NpyFile, Order, TypeChar};
use std::path::Path;

/// The MOTChallenge detection columns before the feature.
pub const DET_COLUMNS: usize = 10;

/// The element type of a detection file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NpyFloat {
    /// `float32` (`<f4`).
    F32,
    /// `float64` (`<f8`), what `generate_detections.py` writes.
    F64,
}

/// What [`read_npy_detections`] checks beyond the format.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NpyOptions {
    /// The feature width the consumer needs (a re-identification model's output length); `None` accepts any.
    pub feature_dim: Option<usize>,
}

/// A detection file's contents.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyDetections {
    /// The detections by frame, in file order within a frame, each with its feature.
    pub dets: FrameDets,
    /// Feature width `D` (columns after the 10 detection columns).
    pub feature_dim: usize,
    /// The file's element type.
    pub dtype: NpyFloat,
}

/// Whether `path` names a `.npy` file (by its extension, any case): what `kestrel track --dets` reads
/// with [`read_npy_detections`] instead of as MOTChallenge text.
pub fn is_npy_path(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
}

/// Reads a DeepSORT detection file (see the module documentation).
pub fn read_npy_detections(path: &Path, opts: &NpyOptions) -> Result<NpyDetections> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_npy_detections(&bytes, path, opts)
}

/// [`read_npy_detections`] on the file's bytes; `path` is only used in errors.
pub fn parse_npy_detections(bytes: &[u8], path: &Path, opts: &NpyOptions) -> Result<NpyDetections> {
    let bad = |msg: String| Error::invalid(Location::file(path), msg);
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(bad(
            "not a NumPy .npy file (it does not start with the \\x93NUMPY magic); expected DeepSORT's \
             detections saved by np.save"
                .into(),
        ));
    }
    // npyz allocates the header length the file declares before reading it: a header longer than the
    // file is refused here first.
    let (header_len, header_start) = header_span(bytes);
    if header_start + header_len > bytes.len() {
        return Err(bad(format!(
            "the header declares {header_len} bytes but the file holds {} after its {header_start}-byte \
             preamble (a truncated or damaged file)",
            bytes.len().saturating_sub(header_start)
        )));
    }
    // npyz parses the header as a Python literal with a parser that backtracks on nested brackets (a
    // 249-byte header of 40 `[` ran for minutes): a header nested deeper than a dictionary holding a
    // tuple, the most a plain float array's header needs, is refused here first.
    let header = &bytes[header_start..header_start + header_len];
    if bracket_depth(header) > 2 {
        return Err(bad(
            "the header nests brackets deeper than {'shape': (...)}: expected a plain float32 or \
             float64 array's header as np.save writes it"
                .into(),
        ));
    }
    // npyz multiplies the shape out unchecked; a header claiming more values than fit in 64 bits is
    // refused here first.
    if let Some(shape) = header_shape(bytes)
        && shape
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(d))
            .is_none()
    {
        return Err(bad(format!(
            "shape {}: more values than any file can hold (a damaged header)",
            shape_text(&shape)
        )));
    }
    let file = NpyFile::new(bytes).map_err(|e| bad(format!("not a readable .npy header: {e}")))?;
    let descr = file.dtype().descr();
    let dtype = match file.dtype() {
        DType::Plain(t) if t.type_char() == TypeChar::Float && t.size_field() == 4 => NpyFloat::F32,
        DType::Plain(t) if t.type_char() == TypeChar::Float && t.size_field() == 8 => NpyFloat::F64,
        _ => {
            return Err(bad(format!(
                "dtype {descr}: expected float32 ('<f4') or float64 ('<f8') values"
            )));
        }
    };
    let shape = file.shape().to_vec();
    let shown = shape_text(&shape);
    let &[rows, cols] = shape.as_slice() else {
        return Err(bad(format!(
            "shape {shown}: expected a 2-D array, one row per detection ({DET_COLUMNS} MOTChallenge \
             detection columns, then the feature)"
        )));
    };
    if cols <= DET_COLUMNS as u64 {
        return Err(bad(format!(
            "shape {shown}: expected more than {DET_COLUMNS} columns ({DET_COLUMNS} MOTChallenge \
             detection columns, then a feature of at least one value)"
        )));
    }
    let feature_dim = cols - DET_COLUMNS as u64;
    if let Some(want) = opts.feature_dim {
        check_feature_dim(path, feature_dim as usize, &shown, want)?;
    }
    // The header's shape must match the data that follows before anything is allocated for it.
    let item = if dtype == NpyFloat::F32 { 4 } else { 8 };
    let order = file.order();
    let expected = rows.checked_mul(cols).and_then(|n| n.checked_mul(item));
    let data = data_bytes(bytes);
    if expected != Some(data.len() as u64) {
        return Err(bad(format!(
            "holds {} bytes of data, expected {rows} x {cols} values of {item} bytes for shape {shown} \
             (a truncated or damaged file)",
            data.len()
        )));
    }
    let values: Vec<f64> = match dtype {
        NpyFloat::F32 => file
            .into_vec::<f32>()
            .map(|v| v.into_iter().map(f64::from).collect()),
        NpyFloat::F64 => file.into_vec::<f64>(),
    }
    .map_err(|e| bad(format!("unreadable data: {e}")))?;
    let (rows, cols) = (rows as usize, cols as usize);
    let at = |r: usize, c: usize| match order {
        Order::C => values[r * cols + c],
        Order::Fortran => values[c * rows + r],
    };
    let mut out = Vec::with_capacity(rows);
    for r in 0..rows {
        let f = at(r, 0);
        if !(f.is_finite() && f >= 1.0 && f.fract() == 0.0 && f <= super::MAX_FRAMES as f64) {
            return Err(bad(format!(
                "row {r} (0-based): column `frame`: expected a 1-based frame number (an integer from 1 to \
                 {}), found {f}",
                super::MAX_FRAMES
            )));
        }
        let frame = f as u32;
        let row = MotRow {
            frame,
            id: -1,
            bbox: BBox::from_tlwh(at(r, 2), at(r, 3), at(r, 4), at(r, 5)),
            conf: at(r, 6),
            class: -1,
            visibility: -1.0,
            world: [-1.0; 3],
        };
        if let Some((field, expected, v)) = det_problem(&row) {
            return Err(bad(format!(
                "row {r} (0-based, frame {frame}): column `{field}`: expected {expected}, found {v}"
            )));
        }
        let mut feature = Vec::with_capacity(cols - DET_COLUMNS);
        for c in DET_COLUMNS..cols {
            let v = at(r, c);
            if !v.is_finite() {
                return Err(bad(format!(
                    "row {r} (0-based, frame {frame}): feature value {} (column {c}) is {v}; expected finite \
                     numbers",
                    c - DET_COLUMNS
                )));
            }
            // A float64 file's feature is narrowed to the f32 a Detection holds (generate_detections'
            // features are float32 values, held exactly).
            feature.push(v as f32);
        }
        let mut det = Detection::new(row.bbox, row.conf);
        det.embedding = Some(feature);
        out.push((frame, det));
    }
    Ok(NpyDetections {
        dets: FrameDets::from_detections(out)?,
        feature_dim: feature_dim as usize,
        dtype,
    })
}

/// The error for a file of features `found` wide (shape text `shape`) used with a model giving `want`.
pub fn check_feature_dim(path: &Path, found: usize, shape: &str, want: usize) -> Result<()> {
    if found == want {
        return Ok(());
    }
    Err(Error::invalid(
        Location::file(path),
        format!(
            "feature width {found} (shape {shape}) does not match the re-identification model's {want}"
        ),
    ))
}

/// The data after the header: the header length is a little-endian u16 after magic + version in format
/// 1.0, a u32 in 2.0 and 3.0 (NumPy's format documentation).
fn data_bytes(bytes: &[u8]) -> &[u8] {
    let (len, start) = header_span(bytes);
    bytes.get(start + len..).unwrap_or(&[])
}

/// The header's declared length and where it starts (after the magic, the version and the length field:
/// 2 bytes of length in version 1, 4 in versions 2 and 3).
fn header_span(bytes: &[u8]) -> (usize, usize) {
    let major = bytes.get(6).copied().unwrap_or(1);
    if major == 1 {
        (
            bytes
                .get(8..10)
                .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]) as usize),
            10,
        )
    } else {
        (
            bytes
                .get(8..12)
                .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
            12,
        )
    }
}

/// The `'shape': (...)` tuple of the header, when it reads as non-negative integers.
/// The deepest nesting of `(`, `[` and `{` in a header, outside quoted strings.
fn bracket_depth(header: &[u8]) -> usize {
    let (mut depth, mut most, mut quote) = (0usize, 0usize, None);
    for &b in header {
        match (quote, b) {
            (Some(q), _) if b == q => quote = None,
            (Some(_), _) => {}
            (None, b'\'' | b'"') => quote = Some(b),
            (None, b'(' | b'[' | b'{') => {
                depth += 1;
                most = most.max(depth);
            }
            (None, b')' | b']' | b'}') => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    most
}

fn header_shape(bytes: &[u8]) -> Option<Vec<u64>> {
    let text = std::str::from_utf8(bytes.get(10..bytes.len().min(10 + 65_536))?).ok()?;
    let start = text.find("'shape'")? + "'shape'".len();
    let open = start + text[start..].find('(')? + 1;
    let close = open + text[open..].find(')')?;
    text[open..close]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.trim_end_matches('L').parse::<u64>().ok())
        .collect()
}

/// A shape as NumPy prints it: `(599, 522)`, `(10,)`.
fn shape_text(shape: &[u64]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `.npy` 1.0 file as `np.save` writes it: magic, version, header padded so the data starts at a
    /// multiple of 64, then the values.
    pub(crate) fn npy_bytes(descr: &str, fortran: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
        let shape = shape_text(&shape.iter().map(|&d| d as u64).collect::<Vec<_>>());
        let mut header = format!(
            "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
            if fortran { "True" } else { "False" }
        );
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    fn f8(values: &[f64]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    fn f4(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    const ROWS: [[f64; 12]; 3] = [
        [
            2.0, -1.0, 10.0, 20.0, 30.0, 60.0, 0.875, -1.0, -1.0, -1.0, 3.0, 4.0,
        ],
        [
            1.0, -1.0, 1.5, 2.5, 3.5, 7.0, 0.5, -1.0, -1.0, -1.0, 0.25, -1.0,
        ],
        [
            2.0, -1.0, 100.0, 20.0, 30.0, 60.0, 0.625, -1.0, -1.0, -1.0, 0.0, 1.0,
        ],
    ];

    fn check_rows(d: &NpyDetections) {
        assert_eq!(d.feature_dim, 2);
        assert_eq!(d.dets.frames(), 1..=2);
        let f1 = d.dets.get(1);
        assert_eq!(f1.len(), 1);
        assert_eq!(f1[0].bbox, BBox::from_tlwh(1.5, 2.5, 3.5, 7.0));
        assert_eq!(f1[0].score, 0.5);
        assert_eq!(f1[0].class, -1);
        assert_eq!(f1[0].embedding.as_deref(), Some(&[0.25f32, -1.0][..]));
        // File order within a frame.
        let f2 = d.dets.get(2);
        assert_eq!(f2.len(), 2);
        assert_eq!(f2[0].score, 0.875);
        assert_eq!(f2[0].embedding.as_deref(), Some(&[3.0f32, 4.0][..]));
        assert_eq!(f2[1].bbox.x1, 100.0);
    }

    #[test]
    fn c_and_fortran_order_float64_and_float32() {
        let p = Path::new("d.npy");
        let flat: Vec<f64> = ROWS.iter().flatten().copied().collect();
        let c = npy_bytes("<f8", false, &[3, 12], &f8(&flat));
        let d = parse_npy_detections(&c, p, &NpyOptions::default()).unwrap();
        assert_eq!(d.dtype, NpyFloat::F64);
        check_rows(&d);
        let fortran: Vec<f64> = (0..12)
            .flat_map(|c| ROWS.iter().map(move |r| r[c]))
            .collect();
        let f = npy_bytes("<f8", true, &[3, 12], &f8(&fortran));
        check_rows(&parse_npy_detections(&f, p, &NpyOptions::default()).unwrap());
        let flat32: Vec<f32> = flat.iter().map(|&v| v as f32).collect();
        let s = npy_bytes("<f4", false, &[3, 12], &f4(&flat32));
        let d = parse_npy_detections(
            &s,
            p,
            &NpyOptions {
                feature_dim: Some(2),
            },
        )
        .unwrap();
        assert_eq!(d.dtype, NpyFloat::F32);
        check_rows(&d);
        // Big-endian values read the same.
        let be: Vec<u8> = flat.iter().flat_map(|v| v.to_be_bytes()).collect();
        check_rows(
            &parse_npy_detections(
                &npy_bytes(">f8", false, &[3, 12], &be),
                p,
                &NpyOptions::default(),
            )
            .unwrap(),
        );
        // No rows: no detections, but the width is known.
        let e = parse_npy_detections(
            &npy_bytes("<f8", false, &[0, 12], &[]),
            p,
            &NpyOptions::default(),
        )
        .unwrap();
        assert!(e.dets.is_empty());
        assert_eq!(e.feature_dim, 2);
    }

    #[test]
    fn truncated_and_huge_shapes_are_refused_before_allocating() {
        let p = Path::new("d.npy");
        let flat: Vec<f64> = ROWS.iter().flatten().copied().collect();
        let mut b = npy_bytes("<f8", false, &[3, 12], &f8(&flat));
        b.truncate(b.len() - 8);
        let e = parse_npy_detections(&b, p, &NpyOptions::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "d.npy: holds 280 bytes of data, expected 3 x 12 values of 8 bytes for shape (3, 12) (a \
             truncated or damaged file)"
        );
        let huge = npy_bytes("<f8", false, &[usize::MAX / 4, 12], &[]);
        let e = parse_npy_detections(&huge, p, &NpyOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("more values than any file can hold"), "{e}");
        // Large but representable: refused by the data length, before any allocation.
        let big = npy_bytes("<f8", false, &[1 << 40, 12], &[]);
        let e = parse_npy_detections(&big, p, &NpyOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds 0 bytes of data"), "{e}");
        let e = parse_npy_detections(b"PK\x03\x04", p, &NpyOptions::default()).unwrap_err();
        assert!(e.to_string().contains("not a NumPy .npy file"), "{e}");
        assert!(is_npy_path(Path::new("a/b.NPY")) && !is_npy_path(Path::new("det.txt")));
    }
}

//! Camera-motion compensation (CMC) for the trackers that use it (BoT-SORT, `best`): where the motion of the
//! camera between two updates comes from, as a 2x3 affine [`Transform`] mapping the previous frame's pixels
//! to the current frame's.
//!
//! - [`CmcMethod::None`]: no compensation (the identity, which leaves a Kalman state unchanged).
//! - [`CmcMethod::File`]: BoT-SORT's precomputed GMC files ([`GmcFile`]; its `cmc_method file`): one line per
//!   update call, `index \t a11 \t a12 \t tx \t a21 \t a22 \t ty`, line k for the k-th update.
//! - [`CmcMethod::Flow`]: kestrel's flow module on the frames ([`FlowCmc`]), the counterpart of BoT-SORT's
//!   `sparseOptFlow`: the frame in gray, halved, Shi-Tomasi corners of the previous frame, pyramidal LK into
//!   this one, a RANSAC partial-affine (similarity) fit, its translation doubled back to full resolution.
//!
//! [`CameraMotion`] is one sequence's source, asked once per update by [`super::run_sequence_with_motion`].
//!
//! ```
//! use kestrel::trackers::cmc::GmcFile;
//! use std::path::Path;
//! let text = "0\t1.000000\t0.000000\t0.000000\t0.000000\t1.000000\t0.000000\t\n\
//!             1\t1.000067\t0.000046\t-0.056213\t-0.000046\t1.000067\t0.004272\t\n";
//! let gmc = GmcFile::parse(text, Path::new("GMC-MOT17-02.txt")).unwrap();
//! assert_eq!(gmc.len(), 2);
//! assert_eq!(gmc.warps()[1].m[0][2], -0.056213);
//! assert!(GmcFile::parse("0\t1\t0\n", Path::new("g.txt")).unwrap_err().to_string().starts_with("g.txt:1:"));
//! ```

use super::params::{FromDefault, ParamValue};
use crate::error::{Error, Location, Result};
use crate::flow::{
    CmcParams, CmcWorkspace, GrayImage, MotionModel, Pyramid, RansacParams, Transform,
    estimate_camera_motion, load_frame,
};
use std::fmt;
use std::path::{Path, PathBuf};

/// The `cmc` parameter: where camera motion comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CmcMethod {
    /// No compensation.
    None,
    /// BoT-SORT's precomputed GMC files (`kestrel track --gmc-dir DIR`).
    File,
    /// kestrel's sparse optical flow on the frames.
    Flow,
}

impl CmcMethod {
    /// The names `--set cmc=...` takes, in declaration order.
    pub const NAMES: [&'static str; 3] = ["none", "file", "flow"];

    /// The parameter's text.
    pub fn name(self) -> &'static str {
        match self {
            CmcMethod::None => "none",
            CmcMethod::File => "file",
            CmcMethod::Flow => "flow",
        }
    }
}

impl fmt::Display for CmcMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl ParamValue for CmcMethod {
    const KIND: &'static str = "none|file|flow";
    fn parse_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim() {
            "none" => Ok(CmcMethod::None),
            "file" => Ok(CmcMethod::File),
            "flow" => Ok(CmcMethod::Flow),
            other => Err(format!(
                "expected one of {}, found {other:?}",
                CmcMethod::NAMES.join(", ")
            )),
        }
    }
    fn from_toml(v: &toml::Value) -> std::result::Result<Self, String> {
        match v {
            toml::Value::String(s) => Self::parse_str(s),
            other => Err(format!(
                "expected one of the strings {}, found {other}",
                CmcMethod::NAMES.join(", ")
            )),
        }
    }
    fn to_text(&self) -> String {
        self.name().to_string()
    }
}

impl FromDefault<&'static str> for CmcMethod {
    /// The declared default, a name of [`CmcMethod::NAMES`] (checked by this module's tests).
    fn from_default(literal: &'static str) -> Self {
        Self::parse_str(literal).unwrap_or(CmcMethod::None)
    }
}

/// One of BoT-SORT's precomputed GMC files: the camera motion of every update call of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct GmcFile {
    path: PathBuf,
    warps: Vec<Transform>,
}

impl GmcFile {
    /// The file BoT-SORT's `GMC` opens for a sequence: `<dir>/GMC-<name>.txt`, the name without a
    /// `-FRCNN`, `-DPM` or `-SDP` detector suffix (`MOT17-02-FRCNN` -> `GMC-MOT17-02.txt`).
    ///
    /// ```
    /// use kestrel::trackers::cmc::GmcFile;
    /// use std::path::Path;
    /// assert_eq!(GmcFile::path_for(Path::new("gmc"), "MOT17-02-FRCNN"), Path::new("gmc/GMC-MOT17-02.txt"));
    /// assert_eq!(GmcFile::path_for(Path::new("gmc"), "MOT20-01"), Path::new("gmc/GMC-MOT20-01.txt"));
    /// ```
    pub fn path_for(dir: &Path, seq_name: &str) -> PathBuf {
        let base = ["-FRCNN", "-DPM", "-SDP"]
            .iter()
            .find_map(|s| seq_name.strip_suffix(s))
            .unwrap_or(seq_name);
        dir.join(format!("GMC-{base}.txt"))
    }

    /// Reads a GMC file (see [`GmcFile::parse`]).
    pub fn read(path: &Path) -> Result<GmcFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses a GMC file: one line per update call, tab-separated, the 0-based update index then the six
    /// entries `a11 a12 tx a21 a22 ty` of the affine (a trailing tab is allowed). The index must count
    /// 0, 1, 2, ... (a file whose lines are out of order would give the wrong motion to every frame); a
    /// missing, extra or non-finite field is an error naming the line. `path` is only used in errors.
    pub fn parse(text: &str, path: &Path) -> Result<GmcFile> {
        let mut warps = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = line.strip_suffix('\r').unwrap_or(line);
            if line.trim().is_empty() {
                return Err(Error::invalid(
                    Location::line(path, line_no),
                    "empty line: expected `index, a11, a12, tx, a21, a22, ty` (tab-separated), one line \
                     per update",
                ));
            }
            let fields: Vec<&str> = line
                .strip_suffix('\t')
                .unwrap_or(line)
                .split('\t')
                .collect();
            if fields.len() != 7 {
                return Err(Error::invalid(
                    Location::line(path, line_no),
                    format!(
                        "{} tab-separated fields: expected 7 (the update index, then a11 a12 tx a21 a22 ty)",
                        fields.len()
                    ),
                ));
            }
            let index = fields[0].trim();
            if index.parse::<usize>().ok() != Some(warps.len()) {
                return Err(Error::parse(
                    path,
                    line_no,
                    "index",
                    format!("update index {}", warps.len()),
                    index,
                ));
            }
            const NAMES: [&str; 6] = ["a11", "a12", "tx", "a21", "a22", "ty"];
            let mut v = [0.0; 6];
            for (k, (slot, name)) in v.iter_mut().zip(NAMES).enumerate() {
                let f = fields[k + 1].trim();
                *slot = match f.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => return Err(Error::parse(path, line_no, name, "a finite number", f)),
                };
            }
            warps.push(Transform::affine([[v[0], v[1], v[2]], [v[3], v[4], v[5]]]));
        }
        if warps.is_empty() {
            return Err(Error::invalid(
                Location::file(path),
                "no lines: expected one affine per update call",
            ));
        }
        Ok(GmcFile {
            path: path.to_path_buf(),
            warps,
        })
    }

    /// The file read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// One warp per update call, in order.
    pub fn warps(&self) -> &[Transform] {
        &self.warps
    }

    /// Number of lines (update calls covered).
    pub fn len(&self) -> usize {
        self.warps.len()
    }

    /// Whether the file holds no line (never: [`GmcFile::parse`] refuses empty files).
    pub fn is_empty(&self) -> bool {
        self.warps.is_empty()
    }
}

/// Halves a gray image by averaging 2x2 blocks with rounding (OpenCV's `resize` to `(w / 2, h / 2)` with
/// `INTER_LINEAR`, which at an exact factor of 2 is its area average); an odd last row or column is dropped.
pub fn half_size(src: &GrayImage, out: &mut GrayImage) {
    let (w, h) = (src.width / 2, src.height / 2);
    out.resize(w, h);
    for y in 0..h {
        let r0 = &src.data[2 * y * src.width..];
        let r1 = &src.data[(2 * y + 1) * src.width..];
        for x in 0..w {
            let s =
                r0[2 * x] as u32 + r0[2 * x + 1] as u32 + r1[2 * x] as u32 + r1[2 * x + 1] as u32;
            out.data[y * w + x] = ((s + 2) >> 2) as u8;
        }
    }
}

/// BoT-SORT's `sparseOptFlow` camera motion on kestrel's flow module. Settings as BoT-SORT's `GMC`:
/// downscale 2, up to 1000 corners of quality 0.01 at least 1 pixel apart (block 3, Shi-Tomasi) on the whole
/// previous frame, OpenCV's LK defaults (21x21 window, 3 levels), a similarity model fitted by RANSAC with
/// `estimateAffinePartial2D`'s defaults (3 px, 2000 iterations, confidence 0.99) and refined on the inliers.
/// The first frame, and a pair where too few points survive, give the identity (as the original).
#[derive(Debug, Clone)]
pub struct FlowCmc {
    params: CmcParams,
    downscale: usize,
    small: GrayImage,
    prev: Pyramid,
    next: Pyramid,
    have_prev: bool,
    ws: CmcWorkspace,
}

impl Default for FlowCmc {
    fn default() -> Self {
        Self::new()
    }
}

impl FlowCmc {
    /// BoT-SORT's settings (see the type's documentation).
    pub fn new() -> Self {
        let params = CmcParams {
            model: MotionModel::Similarity,
            ransac: RansacParams {
                confidence: 0.99,
                ..RansacParams::default()
            },
            ..CmcParams::default()
        };
        FlowCmc {
            params,
            downscale: 2,
            small: GrayImage::new(),
            prev: Pyramid::new(),
            next: Pyramid::new(),
            have_prev: false,
            ws: CmcWorkspace::default(),
        }
    }

    /// The motion from the previous frame given to this one (identity on the first call).
    pub fn apply(&mut self, frame: &GrayImage) -> Transform {
        let img = if self.downscale == 2 {
            half_size(frame, &mut self.small);
            &self.small
        } else {
            frame
        };
        self.next.build(img, self.params.lk.max_level);
        let warp = if self.have_prev {
            estimate_camera_motion(&self.prev, &self.next, &[], &self.params, &mut self.ws)
                .map(|t| {
                    let mut m = t.m;
                    m[0][2] *= self.downscale as f64;
                    m[1][2] *= self.downscale as f64;
                    Transform::affine([m[0], m[1]])
                })
                .unwrap_or_else(Transform::identity)
        } else {
            Transform::identity()
        };
        std::mem::swap(&mut self.prev, &mut self.next);
        self.have_prev = true;
        warp
    }

    /// Forgets the previous frame.
    pub fn reset(&mut self) {
        self.have_prev = false;
    }
}

/// One sequence's camera motion, asked once per update call.
#[derive(Debug, Clone, Default)]
pub enum CameraMotion {
    /// No compensation.
    #[default]
    None,
    /// A GMC file, line by line.
    File {
        /// The file.
        file: GmcFile,
        /// The next line to hand out.
        next: usize,
    },
    /// Optical flow on the sequence's frames.
    Flow {
        /// The estimator.
        cmc: Box<FlowCmc>,
        /// The image of frame `k` is `frames[k - 1]`.
        frames: Vec<PathBuf>,
        /// The decoded frame (reused).
        gray: GrayImage,
    },
}

impl CameraMotion {
    /// Sequence `seq`'s GMC file in `dir` (BoT-SORT's `GMC-<seq>.txt` naming, [`GmcFile::path_for`]) for
    /// a run of `updates` update calls ([`CameraMotion::from_file`]).
    pub fn from_gmc_dir(dir: &Path, seq: &str, updates: usize) -> Result<CameraMotion> {
        CameraMotion::from_file(GmcFile::read(&GmcFile::path_for(dir, seq))?, updates)
    }

    /// A GMC file for a run of `updates` update calls; a file with another number of lines belongs to
    /// another run (another split of the sequence, or another sequence) and is refused.
    pub fn from_file(file: GmcFile, updates: usize) -> Result<CameraMotion> {
        if file.len() != updates {
            return Err(Error::invalid(
                Location::file(file.path()),
                format!(
                    "{} lines, but the sequence runs {updates} update calls: a GMC file holds one line per \
                     update (is it the file of this sequence and split?)",
                    file.len()
                ),
            ));
        }
        Ok(CameraMotion::File { file, next: 0 })
    }

    /// Flow on the images `frames` (frame `k` is `frames[k - 1]`: a sorted folder of `000001.jpg`, ...),
    /// for a run whose last frame is `last_frame`. A folder that ends before it is refused, and so is
    /// one whose numbered file names (`000001.jpg`, ...) do not count 1, 2, 3, ...
    pub fn from_frames(frames: Vec<PathBuf>, last_frame: u32, dir: &Path) -> Result<CameraMotion> {
        if frames.len() < last_frame as usize {
            return Err(Error::invalid(
                Location::file(dir),
                format!(
                    "{} images, but camera motion from flow needs one per frame up to frame {last_frame}",
                    frames.len()
                ),
            ));
        }
        for (k, p) in frames.iter().enumerate() {
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            if let Ok(n) = stem.parse::<u64>()
                && n != k as u64 + 1
            {
                return Err(Error::invalid(
                    Location::file(p),
                    format!(
                        "image number {n} in place {}: frame k must be the k-th image of the folder",
                        k + 1
                    ),
                ));
            }
        }
        Ok(CameraMotion::Flow {
            cmc: Box::default(),
            frames,
            gray: GrayImage::new(),
        })
    }

    /// Whether this source produces any motion.
    pub fn is_none(&self) -> bool {
        matches!(self, CameraMotion::None)
    }

    /// The warp for the next update call, on `frame` (1-based).
    pub fn next_warp(&mut self, frame: u32) -> Result<Transform> {
        match self {
            CameraMotion::None => Ok(Transform::identity()),
            CameraMotion::File { file, next } => {
                let warp = file.warps.get(*next).copied().ok_or_else(|| {
                    Error::invalid(
                        Location::file(file.path()),
                        format!(
                            "no line for update call {} (the file has {})",
                            *next + 1,
                            file.len()
                        ),
                    )
                })?;
                *next += 1;
                Ok(warp)
            }
            CameraMotion::Flow { cmc, frames, gray } => {
                let path = frames
                    .get((frame as usize).wrapping_sub(1))
                    .ok_or_else(|| Error::config(format!("no image for frame {frame}")))?;
                load_frame(path, gray)?;
                Ok(cmc.apply(gray))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_and_default() {
        for name in CmcMethod::NAMES {
            assert_eq!(CmcMethod::parse_str(name).unwrap().name(), name);
            assert_eq!(CmcMethod::from_default(name).name(), name);
        }
        let e = CmcMethod::parse_str("sparseOptFlow").unwrap_err();
        assert!(e.contains("none, file, flow"), "{e}");
        assert!(CmcMethod::from_toml(&toml::Value::Integer(1)).is_err());
    }

    #[test]
    fn gmc_errors_name_the_line() {
        let p = Path::new("GMC-X.txt");
        let ok = "0\t1\t0\t0\t0\t1\t0\t\n";
        assert_eq!(
            GmcFile::parse(ok, p).unwrap().warps()[0],
            Transform::identity()
        );
        let cases = [
            (
                format!("{ok}2\t1\t0\t0\t0\t1\t0\n"),
                "GMC-X.txt:2: field `index`",
            ),
            (
                format!("{ok}1\t1\t0\t0\t0\t1\n"),
                "GMC-X.txt:2: 6 tab-separated fields",
            ),
            (
                format!("{ok}1\t1\t0\tnan\t0\t1\t0\n"),
                "GMC-X.txt:2: field `tx`",
            ),
            (
                format!("{ok}\n1\t1\t0\t0\t0\t1\t0\n"),
                "GMC-X.txt:2: empty line",
            ),
            (String::new(), "GMC-X.txt: no lines"),
        ];
        for (text, want) in cases {
            let e = GmcFile::parse(&text, p).unwrap_err().to_string();
            assert!(e.starts_with(want), "{e:?} should start with {want:?}");
        }
        let file = GmcFile::parse(ok, p).unwrap();
        let e = CameraMotion::from_file(file.clone(), 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("1 lines, but the sequence runs 2 update calls"),
            "{e}"
        );
        let mut m = CameraMotion::from_file(file, 1).unwrap();
        assert_eq!(m.next_warp(7).unwrap(), Transform::identity());
        assert!(m.next_warp(8).is_err());
    }

    #[test]
    fn half_size_rounds_the_block_mean() {
        let src = GrayImage::from_vec(3, 2, vec![1, 2, 9, 3, 4, 9]).unwrap();
        let mut out = GrayImage::new();
        half_size(&src, &mut out);
        // (1 + 2 + 3 + 4 + 2) >> 2 = 3 (10 / 4 = 2.5 rounds up).
        assert_eq!(
            (out.width, out.height, out.data.as_slice()),
            (1, 1, [3u8].as_slice())
        );
    }

    /// A textured frame shifted by (4, -2) pixels: the flow estimate recovers the shift at full resolution.
    #[test]
    fn flow_recovers_a_camera_shift() {
        let (w, h) = (320usize, 240usize);
        let tex = |x: i64, y: i64| -> u8 {
            let v = (x.wrapping_mul(7919) ^ y.wrapping_mul(104729)).rem_euclid(251);
            // Smooth the hash a little so corners are well conditioned.
            ((v / 8) * 8 + ((x / 6 + y / 6) % 2) * 60) as u8
        };
        let frame = |dx: i64, dy: i64| {
            let data = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    tex((x - dx) / 3, (y - dy) / 3)
                })
                .collect();
            GrayImage::from_vec(w, h, data).unwrap()
        };
        let mut cmc = FlowCmc::new();
        assert_eq!(cmc.apply(&frame(0, 0)), Transform::identity());
        let t = cmc.apply(&frame(6, -3));
        let (x, y) = t.apply(100.0, 100.0);
        assert!((x - 106.0).abs() < 0.6 && (y - 97.0).abs() < 0.6, "{t:?}");
    }
}

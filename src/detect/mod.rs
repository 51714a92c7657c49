//! Object detection and re-identification with ONNX models; frame sources (image folders, video through ffmpeg).
//!
//! The path of one frame through a detector:
//!
//! ```text
//! RgbImage ─► preprocess (letterbox / resize, BGR|RGB, scale, mean/std) ─► backend (tract | ort)
//!          ─► decode (YOLOX | YOLOv5 | YOLOv8 | FastestDet) ─► class-aware NMS ─► boxes in the original image
//! ```
//!
//! - [`Detector`] / [`OnnxDetector`]: `detect(&image) -> Vec<Detection>` with boxes in 0-based continuous pixel
//!   coordinates of the original image (MOTChallenge files add 1, see [`crate::detect::write_det_rows`]).
//! - [`Embedder`] / [`reid::OnnxEmbedder`]: L2-normalised appearance embeddings of boxes.
//! - [`source`]: frames from an image folder or, through the `ffmpeg` command, from a video file.
//!
//! Backends: `tract` (pure Rust, always built in) and, with the cargo feature `ort`, onnxruntime loaded at run
//! time from `ORT_DYLIB_PATH` or the `onnxruntime` wheel of a Python environment. [`Backend::Auto`] (the
//! commands' default) runs onnxruntime when that library is found and tract otherwise ([`select`]); the
//! library's [`DetectorOptions::default`] stays tract, so library results do not depend on the environment.
//!
//! ```no_run
//! use kestrel::detect::{Arch, Detector, DetectorOptions, OnnxDetector};
//! let mut det = OnnxDetector::new("yolox_nano.onnx".as_ref(), Arch::Yolox, &DetectorOptions {
//!     classes: Some(vec![0]), // person
//!     ..DetectorOptions::default()
//! })?;
//! let image = kestrel::io::frames::load_rgb("000001.jpg".as_ref())?;
//! for d in det.detect(&image)? {
//!     println!("{:?} {:.3}", d.bbox, d.score);
//! }
//! # Ok::<(), kestrel::Error>(())
//! ```

pub mod classes;
pub mod decode;
pub mod nms;
#[cfg(feature = "ort")]
pub mod ort_backend;
pub mod preprocess;
pub mod reid;
pub mod select;
pub mod source;
#[cfg(feature = "tract")]
pub mod tract_backend;

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use image::RgbImage;

pub use decode::{Arch, DecodeParams};
pub use preprocess::{Geometry, PreprocessConfig, Preprocessor};
pub use select::{BackendChoice, OrtSearch, resolve_backend};

use crate::error::Location;
use crate::{Detection, Error, Result};

/// A scored box in network-input pixels, before NMS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// `[x1, y1, x2, y2]` in input pixels.
    pub bbox: [f32; 4],
    /// Score (objectness x class, or the class score).
    pub score: f32,
    /// Class index.
    pub class: u32,
}

/// Which ONNX runtime executes the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// onnxruntime when this build has it and its library is found, tract otherwise (see [`select`]).
    Auto,
    /// `tract-onnx` (pure Rust; the library default).
    #[default]
    Tract,
    /// onnxruntime through the `ort` crate (cargo feature `ort`; library from `ORT_DYLIB_PATH` or a Python
    /// environment, see [`select`]).
    Ort,
}

impl Backend {
    /// Parses `auto`, `tract` or `ort` (also `onnxruntime`).
    pub fn parse(s: &str) -> Result<Backend> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Backend::Auto),
            "tract" => Ok(Backend::Tract),
            "ort" | "onnxruntime" => Ok(Backend::Ort),
            other => Err(Error::config(format!(
                "unknown backend `{other}`: expected auto, tract or ort"
            ))),
        }
    }

    /// `auto`, `tract` or `ort`.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Tract => "tract",
            Backend::Ort => "ort",
        }
    }

    /// Whether this build includes the backend (`Auto`: always, it falls back to tract).
    pub fn is_compiled(self) -> bool {
        match self {
            Backend::Auto => true,
            Backend::Tract => cfg!(feature = "tract"),
            Backend::Ort => cfg!(feature = "ort"),
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = Error;
    fn from_str(s: &str) -> Result<Backend> {
        Backend::parse(s)
    }
}

/// The input shape a model is prepared for: each of `N, C, H, W` either given or taken from the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputShape {
    /// Batch size; `None` keeps the model's (or a symbolic batch when the model's is symbolic).
    pub batch: Option<usize>,
    /// Input height; `None` = the model's declared height.
    pub height: Option<usize>,
    /// Input width; `None` = the model's declared width.
    pub width: Option<usize>,
}

impl InputShape {
    /// Combines the request with the model's declared `[N, C, H, W]`; height and width must end up known.
    pub fn resolve(&self, declared: &[Option<usize>], path: &Path) -> Result<Vec<Option<usize>>> {
        if declared.len() != 4 {
            return Err(Error::invalid(
                Location::file(path),
                format!(
                    "the model input has {} dimensions, expected 4 (N, C, H, W)",
                    declared.len()
                ),
            ));
        }
        let c = declared[1].unwrap_or(3);
        if c != 3 {
            return Err(Error::invalid(
                Location::file(path),
                format!("the model input has {c} channels, expected 3"),
            ));
        }
        let pick = |req: Option<usize>, dec: Option<usize>, name: &str| -> Result<usize> {
            match (req, dec) {
                (Some(r), Some(d)) if r != d => Err(Error::config(format!(
                    "{}: the model's input {name} is fixed at {d}, not {r}; drop --input-size or re-export the model",
                    path.display()
                ))),
                (Some(r), _) => Ok(r),
                (None, Some(d)) => Ok(d),
                (None, None) => Err(Error::config(format!(
                    "{}: the model's input {name} is not fixed; give --input-size",
                    path.display()
                ))),
            }
        };
        let h = pick(self.height, declared[2], "height")?;
        let w = pick(self.width, declared[3], "width")?;
        let n = match (self.batch, declared[0]) {
            (Some(b), Some(d)) if b != d => {
                return Err(Error::config(format!(
                    "{}: the model's batch is fixed at {d}, not {b}",
                    path.display()
                )));
            }
            (b, d) => b.or(d),
        };
        Ok(vec![n, Some(3), Some(h), Some(w)])
    }
}

/// A prepared ONNX model with one f32 input and (at least) one f32 output.
pub trait InferenceBackend: Send {
    /// `tract` or `ort`.
    fn name(&self) -> &'static str;
    /// The `[N, C, H, W]` input shape the model was prepared for (`None` = symbolic batch).
    fn input_shape(&self) -> &[Option<usize>];
    /// Runs the model on `input` (row-major, `shape`), copies the first output into `output` (reused) and
    /// returns its shape.
    fn run(&mut self, input: &[f32], shape: &[usize], output: &mut Vec<f32>) -> Result<Vec<usize>>;
}

/// The declared `[N, C, H, W]` input shape of an ONNX file (`None` where symbolic).
pub fn declared_input_shape(path: &Path) -> Result<Vec<Option<usize>>> {
    #[cfg(feature = "tract")]
    {
        tract_backend::declared_input_shape(path)
    }
    #[cfg(not(feature = "tract"))]
    {
        let _ = path;
        Ok(vec![None; 4])
    }
}

/// Loads `path` with `backend` for `shape` (see [`InputShape`]); `threads` intra-op threads. `Auto` and `Ort`
/// are resolved in the process environment ([`OrtSearch::from_env`]); the choice comes back with the model.
pub fn open_backend(
    backend: Backend,
    path: &Path,
    shape: &InputShape,
    threads: usize,
) -> Result<(Box<dyn InferenceBackend>, BackendChoice)> {
    if !path.is_file() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "model file not found"),
        ));
    }
    let mut choice = resolve_backend(backend, &OrtSearch::from_env(), cfg!(feature = "ort"))?;
    match open_chosen(&choice, path, shape, threads) {
        Ok(model) => Ok((model, choice)),
        // A library that is found but does not load (too old, wrong platform) must not stop a command that
        // did not ask for onnxruntime: auto goes on with tract, saying why. A model that neither runtime
        // opens reports onnxruntime's error.
        Err(e) if choice.requested == Backend::Auto && choice.backend == Backend::Ort => {
            let fallback = resolve_backend(Backend::Tract, &OrtSearch::default(), false)?;
            match open_chosen(&fallback, path, shape, threads) {
                Ok(model) => {
                    choice.reason = format!("{}, which failed: {e}", choice.reason);
                    choice.backend = Backend::Tract;
                    choice.library = None;
                    Ok((model, choice))
                }
                Err(_) => Err(e),
            }
        }
        Err(e) => Err(e),
    }
}

fn open_chosen(
    choice: &BackendChoice,
    path: &Path,
    shape: &InputShape,
    threads: usize,
) -> Result<Box<dyn InferenceBackend>> {
    match choice.backend {
        Backend::Ort => {
            #[cfg(feature = "ort")]
            if let Some(lib) = choice.library.as_deref() {
                return Ok(Box::new(ort_backend::OrtBackend::load(
                    path, shape, threads, lib,
                )?));
            }
            // resolve_backend gives Ort only with a library and in a build with the feature.
            Err(Error::config(
                "--backend ort: onnxruntime's library was not found or this build lacks the `ort` feature",
            ))
        }
        _ => {
            #[cfg(feature = "tract")]
            {
                Ok(Box::new(tract_backend::TractBackend::load(
                    path, shape, threads,
                )?))
            }
            #[cfg(not(feature = "tract"))]
            {
                let _ = (path, shape, threads);
                Err(Error::config(
                    "this kestrel was built without the `tract` feature; use --backend ort",
                ))
            }
        }
    }
}

/// Milliseconds spent in each stage of one [`Detector::detect`] call.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Resize, layout and normalisation.
    pub preprocess_ms: f64,
    /// The model run.
    pub inference_ms: f64,
    /// Decoding, NMS and mapping boxes back.
    pub postprocess_ms: f64,
}

/// Anything that turns an image into detections.
pub trait Detector: Send {
    /// Detections in 0-based continuous pixel coordinates of `image`, in descending score.
    fn detect(&mut self, image: &RgbImage) -> Result<Vec<Detection>>;

    /// Stage timings of the latest [`detect`](Self::detect) call, when the detector measures them.
    fn last_times(&self) -> Option<StageTimes> {
        None
    }
}

/// Watches the first frames a detector runs on: a model that finds no box above its threshold in all of
/// them is almost always decoded as the wrong family (`--arch yolov5` on a YOLOX model gives no box, not an
/// error) or run with too high a threshold, and a run that goes on silently writes empty results.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirstFramesCheck {
    frames: usize,
    boxes: usize,
}

impl FirstFramesCheck {
    /// The frames watched.
    pub const FRAMES: usize = 10;

    /// Counts one frame's boxes; `true` exactly once: at the [`FRAMES`](Self::FRAMES)-th frame, when none
    /// of the frames had a box.
    pub fn observe(&mut self, boxes: usize) -> bool {
        if self.frames >= Self::FRAMES {
            return false;
        }
        self.frames += 1;
        self.boxes += boxes;
        self.frames == Self::FRAMES && self.boxes == 0
    }

    /// At the end of a run: `true` when it had frames, fewer than [`FRAMES`](Self::FRAMES), and no box
    /// (a run of `FRAMES` or more was told by [`observe`](Self::observe) already).
    pub fn short_run_without_boxes(&self) -> bool {
        self.frames > 0 && self.frames < Self::FRAMES && self.boxes == 0
    }

    /// Frames counted so far (at most [`FRAMES`](Self::FRAMES)).
    pub fn frames(&self) -> usize {
        self.frames
    }
}

/// Anything that turns boxes of an image into appearance embeddings.
pub trait Embedder: Send {
    /// One L2-normalised embedding per box (boxes in 0-based continuous pixels of `image`).
    fn embed(&mut self, image: &RgbImage, boxes: &[crate::BBox]) -> Result<Vec<Vec<f32>>>;

    /// Length of each embedding (known after the first call for models with a free output size).
    fn dim(&self) -> Option<usize>;
}

/// Options of [`OnnxDetector`]; `Default` = tract, the model's input size, conf 0.3, NMS 0.45, all classes.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorOptions {
    /// The ONNX runtime.
    pub backend: Backend,
    /// Network input `(width, height)`; `None` = the model's declared size.
    pub input_size: Option<(u32, u32)>,
    /// Keep candidates with score strictly above this.
    pub conf: f32,
    /// NMS IoU threshold (suppress when IoU is greater).
    pub nms: f64,
    /// Class indices to keep; `None` = all.
    pub classes: Option<Vec<usize>>,
    /// Let boxes of different classes suppress each other.
    pub class_agnostic_nms: bool,
    /// Keep at most this many detections per image (highest scores).
    pub max_detections: usize,
    /// Intra-op threads (tract: 1 only).
    pub threads: usize,
    /// Override the architecture's preprocessing (size fields are replaced by the input size).
    pub preprocess: Option<PreprocessConfig>,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        DetectorOptions {
            backend: Backend::Tract,
            input_size: None,
            conf: 0.3,
            nms: 0.45,
            classes: None,
            class_agnostic_nms: false,
            max_detections: usize::MAX,
            threads: 1,
            preprocess: None,
        }
    }
}

/// The preprocessing each architecture's reference code uses, for an input of `w x h`.
pub fn default_preprocess(arch: Arch, w: u32, h: u32) -> PreprocessConfig {
    match arch {
        Arch::Yolox => PreprocessConfig::yolox(w, h),
        Arch::Yolov5 | Arch::Yolov8 => PreprocessConfig::ultralytics(w, h),
        Arch::FastestDet => PreprocessConfig::fastestdet(w, h),
    }
}

/// An ONNX detector: preprocessing, a backend, a decoder and NMS, with all per-frame buffers kept.
pub struct OnnxDetector {
    arch: Arch,
    backend: Box<dyn InferenceBackend>,
    choice: BackendChoice,
    pre: Preprocessor,
    opts: DetectorOptions,
    allowed: Option<Vec<bool>>,
    input: Vec<f32>,
    output: Vec<f32>,
    candidates: Vec<Candidate>,
    keep: Vec<usize>,
    times: StageTimes,
}

impl std::fmt::Debug for OnnxDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxDetector")
            .field("arch", &self.arch)
            .field("backend", &self.backend.name())
            .field("preprocess", self.pre.config())
            .finish()
    }
}

impl OnnxDetector {
    /// Loads `model` for `arch`; the model is optimised for its input shape once, here.
    pub fn new(model: &Path, arch: Arch, opts: &DetectorOptions) -> Result<Self> {
        if !(0.0..=1.0).contains(&opts.nms) {
            return Err(Error::config(format!(
                "NMS threshold {} is outside [0, 1]",
                opts.nms
            )));
        }
        if !opts.conf.is_finite() {
            return Err(Error::config("confidence threshold is not a number"));
        }
        let shape = InputShape {
            batch: Some(1),
            width: opts.input_size.map(|s| s.0 as usize),
            height: opts.input_size.map(|s| s.1 as usize),
        };
        let (backend, choice) = open_backend(opts.backend, model, &shape, opts.threads)?;
        let s = backend.input_shape();
        let (h, w) = (s[2].unwrap_or(0) as u32, s[3].unwrap_or(0) as u32);
        let mut cfg = opts
            .preprocess
            .clone()
            .unwrap_or_else(|| default_preprocess(arch, w, h));
        cfg.width = w;
        cfg.height = h;
        let pre = Preprocessor::new(cfg);
        Ok(OnnxDetector {
            arch,
            backend,
            choice,
            input: vec![0.0; pre.config().tensor_len()],
            pre,
            allowed: None,
            opts: opts.clone(),
            output: Vec::new(),
            candidates: Vec::new(),
            keep: Vec::new(),
            times: StageTimes::default(),
        })
    }

    /// The architecture.
    pub fn arch(&self) -> Arch {
        self.arch
    }

    /// The backend's name (`tract` or `ort`): the one that runs, also under [`Backend::Auto`].
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// How the backend was chosen (what was asked for, and for `auto` why it became what runs).
    pub fn backend_choice(&self) -> &BackendChoice {
        &self.choice
    }

    /// Network input `(width, height)`.
    pub fn input_size(&self) -> (u32, u32) {
        (self.pre.config().width, self.pre.config().height)
    }

    /// The preprocessing in use.
    pub fn preprocess_config(&self) -> &PreprocessConfig {
        self.pre.config()
    }

    /// Like [`Detector::detect`], appending to a reused vector (cleared first).
    pub fn detect_into(&mut self, image: &RgbImage, out: &mut Vec<Detection>) -> Result<()> {
        out.clear();
        let (iw, ih) = image.dimensions();
        if iw == 0 || ih == 0 {
            return Err(Error::config("cannot detect on an empty image"));
        }
        let t0 = Instant::now();
        let geom = self.pre.run(image, &mut self.input);
        let t1 = Instant::now();
        let (w, h) = self.input_size();
        let shape = [1, 3, h as usize, w as usize];
        let out_shape = self.backend.run(&self.input, &shape, &mut self.output)?;
        let t2 = Instant::now();
        self.postprocess(&out_shape, &geom, out)?;
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        self.times = StageTimes {
            preprocess_ms: ms(t0, t1),
            inference_ms: ms(t1, t2),
            postprocess_ms: ms(t2, t3),
        };
        Ok(())
    }

    fn postprocess(
        &mut self,
        out_shape: &[usize],
        geom: &Geometry,
        out: &mut Vec<Detection>,
    ) -> Result<()> {
        // The class mask depends on the number of classes, known from the first output.
        let nc = match self.arch {
            Arch::Yolox | Arch::Yolov5 => out_shape.last().map(|c| c.saturating_sub(5)),
            Arch::Yolov8 => out_shape
                .get(out_shape.len().wrapping_sub(2))
                .map(|c| c.saturating_sub(4)),
            Arch::FastestDet => out_shape
                .get(out_shape.len().wrapping_sub(3))
                .map(|c| c.saturating_sub(5)),
        }
        .unwrap_or(0);
        if let Some(cls) = &self.opts.classes
            && self.allowed.as_ref().is_none_or(|a| a.len() != nc)
        {
            self.allowed = Some(classes::class_mask(cls, nc));
        }
        let params = DecodeParams {
            conf: self.opts.conf,
            allowed: self.allowed.as_deref(),
        };
        let (w, h) = self.input_size();
        self.candidates.clear();
        decode::decode(
            self.arch,
            &self.output,
            out_shape,
            w as usize,
            h as usize,
            &params,
            &mut self.candidates,
        )?;
        nms::nms_with(
            &self.candidates,
            self.opts.nms,
            !self.opts.class_agnostic_nms,
            &mut self.keep,
        );
        for &k in self.keep.iter().take(self.opts.max_detections) {
            let c = &self.candidates[k];
            let (x1, y1) = geom.to_original(c.bbox[0] as f64, c.bbox[1] as f64);
            let (x2, y2) = geom.to_original(c.bbox[2] as f64, c.bbox[3] as f64);
            out.push(Detection::with_class(
                crate::BBox::new(x1, y1, x2, y2),
                c.score as f64,
                c.class as i32,
            ));
        }
        Ok(())
    }
}

impl Detector for OnnxDetector {
    fn detect(&mut self, image: &RgbImage) -> Result<Vec<Detection>> {
        let mut out = Vec::new();
        self.detect_into(image, &mut out)?;
        Ok(out)
    }

    fn last_times(&self) -> Option<StageTimes> {
        Some(self.times)
    }
}

/// Writes one frame's detections as MOTChallenge det rows `frame,-1,x+1,y+1,w,h,score,-1,-1,-1`
/// (1-based pixel convention: the 0-based continuous coordinates of the detector plus one).
///
/// ```
/// use kestrel::{BBox, Detection};
/// let mut s = Vec::new();
/// kestrel::detect::write_det_rows(&mut s, 7, &[Detection::new(BBox::from_tlwh(10.0, 20.0, 5.0, 6.0), 0.5)]).unwrap();
/// assert_eq!(String::from_utf8(s).unwrap(), "7,-1,11.0000,21.0000,5.0000,6.0000,0.500000,-1,-1,-1\n");
/// ```
pub fn write_det_rows(w: &mut dyn Write, frame: u32, dets: &[Detection]) -> std::io::Result<()> {
    for d in dets {
        let [x, y, bw, bh] = d.bbox.tlwh();
        writeln!(
            w,
            "{frame},-1,{:.4},{:.4},{:.4},{:.4},{:.6},-1,-1,-1",
            x + 1.0,
            y + 1.0,
            bw,
            bh,
            d.score
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_frames_check_tells_once() {
        let mut c = FirstFramesCheck::default();
        let told: Vec<bool> = (0..15).map(|_| c.observe(0)).collect();
        assert_eq!(
            told.iter().position(|&t| t),
            Some(FirstFramesCheck::FRAMES - 1)
        );
        assert_eq!(told.iter().filter(|&&t| t).count(), 1);
        assert!(!c.short_run_without_boxes());
        // One box anywhere in the first frames: nothing to tell, even if later frames are empty.
        let mut c = FirstFramesCheck::default();
        assert!(!(0..9).any(|_| c.observe(0)));
        assert!(c.short_run_without_boxes());
        assert!(!c.observe(1));
        assert!(!(0..20).any(|_| c.observe(0)));
        assert!(!c.short_run_without_boxes());
        assert_eq!(c.frames(), FirstFramesCheck::FRAMES);
        assert!(!FirstFramesCheck::default().short_run_without_boxes());
    }

    #[test]
    fn input_shape_resolution() {
        let p = Path::new("m.onnx");
        let fixed = [Some(1), Some(3), Some(416), Some(416)];
        let s = InputShape::default().resolve(&fixed, p).unwrap();
        assert_eq!(s, vec![Some(1), Some(3), Some(416), Some(416)]);
        let e = InputShape {
            height: Some(640),
            width: Some(640),
            batch: None,
        }
        .resolve(&fixed, p)
        .unwrap_err();
        assert!(e.to_string().contains("fixed at 416"));
        let free = [None, Some(3), None, None];
        assert!(
            InputShape::default()
                .resolve(&free, p)
                .unwrap_err()
                .to_string()
                .contains("--input-size")
        );
        let s = InputShape {
            batch: None,
            height: Some(256),
            width: Some(128),
        }
        .resolve(&free, p)
        .unwrap();
        assert_eq!(s, vec![None, Some(3), Some(256), Some(128)]);
    }

    #[test]
    fn backend_names() {
        assert_eq!(Backend::parse("ORT").unwrap(), Backend::Ort);
        for b in [Backend::Auto, Backend::Tract, Backend::Ort] {
            assert_eq!(Backend::parse(b.name()).unwrap(), b);
        }
        let e = Backend::parse("cuda").unwrap_err().to_string();
        assert!(e.contains("expected auto, tract or ort"), "{e}");
        assert!(Backend::Tract.is_compiled() || !cfg!(feature = "tract"));
    }
}

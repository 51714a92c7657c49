//! Re-identification embeddings: crop each box, resize to the model input, normalise, run all crops of a
//! frame as one batch, L2-normalise.
//!
//! Crops follow the OSNet reference (`reference/osnet_vtest/README.md`): the box is rounded outward to whole
//! pixels (`floor` of the left/top edge, `ceil` of the right/bottom edge; pixel `i` covers `[i, i + 1)`) and
//! clamped to the image, then resized with OpenCV's bilinear filter to 128x256 (width x height), RGB, `/255`,
//! ImageNet mean / std.
//!
//! ```
//! use kestrel::{BBox, detect::reid::crop_bounds};
//! // [10.2, 20.7] x [5.5, 9.0] -> columns 10..21, rows 5..9 (end exclusive).
//! assert_eq!(crop_bounds(&BBox::new(10.2, 5.5, 20.7, 9.0), 100, 100), (10, 5, 21, 9));
//! // Clamped to a 15x8 image, and never empty.
//! assert_eq!(crop_bounds(&BBox::new(10.2, 5.5, 20.7, 9.0), 15, 8), (10, 5, 15, 8));
//! assert_eq!(crop_bounds(&BBox::new(-9.0, -9.0, -5.0, -5.0), 15, 8), (0, 0, 1, 1));
//! ```

use std::path::Path;

use image::RgbImage;

use super::{
    Backend, BackendChoice, Embedder, InferenceBackend, InputShape, PreprocessConfig, Preprocessor,
};
use crate::{BBox, Error, Result};

/// Integer crop `(x1, y1, x2, y2)` (end exclusive) of a box: rounded outward, clamped to `width x height`,
/// and at least one pixel.
pub fn crop_bounds(b: &BBox, width: u32, height: u32) -> (u32, u32, u32, u32) {
    let clamp = |v: f64, hi: u32| -> u32 {
        if v.is_nan() {
            0
        } else {
            v.clamp(0.0, hi as f64) as u32
        }
    };
    let mut x1 = clamp(b.x1.floor(), width);
    let mut y1 = clamp(b.y1.floor(), height);
    let x2 = clamp(b.x2.ceil(), width);
    let y2 = clamp(b.y2.ceil(), height);
    // A box entirely outside (or degenerate) still gets the nearest pixel, so every box has an embedding.
    x1 = x1.min(width.saturating_sub(1));
    y1 = y1.min(height.saturating_sub(1));
    (x1, y1, x2.max(x1 + 1), y2.max(y1 + 1))
}

/// Scales `v` to unit L2 norm in place (computed in f64); a zero vector stays zero.
pub fn l2_normalize(v: &mut [f32]) {
    let n = v.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt();
    if n > 0.0 {
        for x in v.iter_mut() {
            *x = (*x as f64 / n) as f32;
        }
    }
}

/// Options of [`OnnxEmbedder`]; `Default` = tract, 128x256 input, ImageNet normalisation, batches of 32.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbedderOptions {
    /// The ONNX runtime.
    pub backend: Backend,
    /// Crop size `(width, height)` fed to the model.
    pub input_size: (u32, u32),
    /// Most crops in one model run (a frame with more boxes runs several batches).
    pub max_batch: usize,
    /// Intra-op threads (tract: 1 only).
    pub threads: usize,
    /// Preprocessing (size fields are replaced by `input_size`); `None` = RGB, /255, ImageNet mean / std.
    pub preprocess: Option<PreprocessConfig>,
}

impl Default for EmbedderOptions {
    fn default() -> Self {
        EmbedderOptions {
            backend: Backend::Tract,
            input_size: (128, 256),
            max_batch: 32,
            threads: 1,
            preprocess: None,
        }
    }
}

/// An ONNX re-identification model (OSNet and other torchreid exports: `[N, 3, H, W]` in, `[N, D]` out).
pub struct OnnxEmbedder {
    backend: Box<dyn InferenceBackend>,
    choice: BackendChoice,
    pre: Preprocessor,
    max_batch: usize,
    fixed_batch: Option<usize>,
    input: Vec<f32>,
    output: Vec<f32>,
    dim: Option<usize>,
}

impl std::fmt::Debug for OnnxEmbedder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxEmbedder")
            .field("backend", &self.backend.name())
            .field("preprocess", self.pre.config())
            .field("dim", &self.dim)
            .finish()
    }
}

impl OnnxEmbedder {
    /// Loads `model`; a model with a symbolic batch is prepared once for any batch size.
    pub fn new(model: &Path, opts: &EmbedderOptions) -> Result<Self> {
        if opts.max_batch == 0 {
            return Err(Error::config("the re-id batch size must be at least 1"));
        }
        let (w, h) = opts.input_size;
        let shape = InputShape {
            batch: None,
            width: Some(w as usize),
            height: Some(h as usize),
        };
        let (backend, choice) = super::open_backend(opts.backend, model, &shape, opts.threads)?;
        let fixed_batch = backend.input_shape()[0];
        let mut cfg = opts
            .preprocess
            .clone()
            .unwrap_or_else(|| PreprocessConfig::imagenet(w, h));
        cfg.width = w;
        cfg.height = h;
        let max_batch = fixed_batch.unwrap_or(opts.max_batch);
        Ok(OnnxEmbedder {
            backend,
            choice,
            pre: Preprocessor::new(cfg),
            max_batch,
            fixed_batch,
            input: Vec::new(),
            output: Vec::new(),
            dim: None,
        })
    }

    /// The backend that runs (`tract` or `ort`).
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// How the backend was chosen (see [`super::select`]).
    pub fn backend_choice(&self) -> &BackendChoice {
        &self.choice
    }

    /// The raw (not normalised) embeddings of `boxes`, row-major into `out`; returns the embedding length.
    pub fn embed_raw(
        &mut self,
        image: &RgbImage,
        boxes: &[BBox],
        out: &mut Vec<f32>,
    ) -> Result<usize> {
        out.clear();
        let (iw, ih) = image.dimensions();
        if iw == 0 || ih == 0 {
            return Err(Error::config("cannot crop boxes from an empty image"));
        }
        let one = self.pre.config().tensor_len();
        let (w, h) = (
            self.pre.config().width as usize,
            self.pre.config().height as usize,
        );
        let mut dim = self.dim.unwrap_or(0);
        for chunk in boxes.chunks(self.max_batch) {
            // A model with a fixed batch gets padded batches (the padding rows are ignored).
            let n = self.fixed_batch.unwrap_or(chunk.len());
            self.input.resize(n * one, 0.0);
            for (i, b) in chunk.iter().enumerate() {
                let (x1, y1, x2, y2) = crop_bounds(b, iw, ih);
                self.pre.run_region(
                    image.as_raw(),
                    iw as usize * 3,
                    x1,
                    y1,
                    x2 - x1,
                    y2 - y1,
                    &mut self.input[i * one..(i + 1) * one],
                );
            }
            let shape = self
                .backend
                .run(&self.input, &[n, 3, h, w], &mut self.output)?;
            if shape.len() != 2 || shape[0] != n {
                return Err(Error::Other(format!(
                    "re-id model output has shape {shape:?}, expected [{n}, D]"
                )));
            }
            dim = shape[1];
            out.extend_from_slice(&self.output[..chunk.len() * dim]);
        }
        if !boxes.is_empty() {
            self.dim = Some(dim);
        }
        Ok(dim)
    }
}

impl Embedder for OnnxEmbedder {
    fn embed(&mut self, image: &RgbImage, boxes: &[BBox]) -> Result<Vec<Vec<f32>>> {
        let mut flat = Vec::new();
        let dim = self.embed_raw(image, boxes, &mut flat)?;
        Ok(flat
            .chunks_exact(dim.max(1))
            .map(|row| {
                let mut v = row.to_vec();
                l2_normalize(&mut v);
                v
            })
            .collect())
    }

    fn dim(&self) -> Option<usize> {
        self.dim
    }
}

/// Cosine similarity of two vectors (f64 accumulation); 0 when either is zero.
pub fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
    for (&x, &y) in a.iter().zip(b) {
        ab += x as f64 * y as f64;
        aa += x as f64 * x as f64;
        bb += y as f64 * y as f64;
    }
    if aa > 0.0 && bb > 0.0 {
        ab / (aa.sqrt() * bb.sqrt())
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crops_round_outward_and_clamp() {
        // Whole-pixel edges stay put: [3, 7) x [2, 4).
        assert_eq!(
            crop_bounds(&BBox::new(3.0, 2.0, 7.0, 4.0), 10, 10),
            (3, 2, 7, 4)
        );
        assert_eq!(
            crop_bounds(&BBox::new(-2.5, 2.1, 7.01, 11.0), 10, 10),
            (0, 2, 8, 10)
        );
        // Degenerate (zero width) box still yields one column.
        assert_eq!(
            crop_bounds(&BBox::new(4.0, 4.0, 4.0, 6.0), 10, 10),
            (4, 4, 5, 6)
        );
        // Entirely right of the image: the last column.
        assert_eq!(
            crop_bounds(&BBox::new(12.0, 0.0, 15.0, 3.0), 10, 10),
            (9, 0, 10, 3)
        );
    }

    #[test]
    fn l2_and_cosine() {
        let mut v = [3.0f32, 4.0];
        l2_normalize(&mut v);
        assert_eq!(v, [0.6, 0.8]);
        assert!((cosine(&[1.0, 0.0], &[1.0, 1.0]) - 0.5f64.sqrt()).abs() < 1e-12);
        let mut z = [0.0f32; 3];
        l2_normalize(&mut z);
        assert_eq!(z, [0.0; 3]);
    }
}

/// One embedding row of `kestrel embed`: frame, 0-based detection index in the det file, values.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddingRow {
    /// 1-based frame number.
    pub frame: u32,
    /// 0-based index of the detection among all rows of the detection file (frame order, file order within
    /// a frame).
    pub det_index: usize,
    /// The embedding.
    pub values: Vec<f32>,
}

/// Writes embeddings atomically: `.npy` (float32 `[N, D]`, row order of `rows`) or `.csv`
/// (`frame,det_index,e0..` header, `%.9g`-like shortest round-trip floats).
pub fn write_embeddings(path: &Path, rows: &[EmbeddingRow]) -> Result<()> {
    let dim = rows.first().map_or(0, |r| r.values.len());
    if let Some(r) = rows.iter().find(|r| r.values.len() != dim) {
        return Err(Error::Other(format!(
            "embedding of frame {} detection {} has length {}, expected {dim}",
            r.frame,
            r.det_index,
            r.values.len()
        )));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let io = |e: std::io::Error| Error::io(path, e);
    match ext.as_str() {
        "npy" => crate::io::atomic::write_atomic(path, |w| {
            let mut header = format!(
                "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}), }}",
                rows.len(),
                dim
            );
            // Magic (6) + version (2) + header length (2) + header + '\n', padded to a multiple of 64.
            let total = 10 + header.len() + 1;
            header.push_str(&" ".repeat(total.div_ceil(64) * 64 - total));
            header.push('\n');
            w.write_all(b"\x93NUMPY\x01\x00").map_err(io)?;
            w.write_all(&(header.len() as u16).to_le_bytes())
                .map_err(io)?;
            w.write_all(header.as_bytes()).map_err(io)?;
            for r in rows {
                for v in &r.values {
                    w.write_all(&v.to_le_bytes()).map_err(io)?;
                }
            }
            Ok(())
        }),
        "csv" => crate::io::atomic::write_atomic(path, |w| {
            let mut line = String::from("frame,det_index");
            for k in 0..dim {
                line.push_str(&format!(",e{k}"));
            }
            writeln!(w, "{line}").map_err(io)?;
            for r in rows {
                line.clear();
                line.push_str(&format!("{},{}", r.frame, r.det_index));
                for v in &r.values {
                    line.push_str(&format!(",{v}"));
                }
                writeln!(w, "{line}").map_err(io)?;
            }
            Ok(())
        }),
        _ => Err(Error::config(format!(
            "{}: unknown embedding output format (expected a .npy or .csv file name)",
            path.display()
        ))),
    }
}

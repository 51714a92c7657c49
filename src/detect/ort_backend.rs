//! Optional backend: onnxruntime through the `ort` crate, loaded at run time (`load-dynamic`).
//!
//! The library is the `libonnxruntime.so` a user already has: the one in the PyPI `onnxruntime` wheel
//! (`site-packages/onnxruntime/capi/libonnxruntime.so.1.*`), a system package, or a GPU build. Its path comes
//! from `ORT_DYLIB_PATH` or a Python environment ([`super::select`]); nothing is ever downloaded. `ort`
//! 2.0.0-rc.15 built without its `api-*` features needs ONNX Runtime 1.17 or newer (C API version 17); newer
//! libraries are accepted.
//!
//! Sessions mirror the reference scripts: full graph optimisation, sequential execution, `threads` intra-op
//! threads and one inter-op thread.

use std::path::Path;
use std::sync::{Arc, OnceLock};

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::TensorRef;

use super::{InferenceBackend, InputShape};
use crate::{Error, Result};

/// The environment, or why it could not be made (with the error it came from, shared because every later
/// call reports the same failure: the library is loaded once per process).
type EnvResult =
    std::result::Result<ort::environment::Environment, (String, Option<Arc<DynError>>)>;
type DynError = dyn std::error::Error + Send + Sync + 'static;

static ENV: OnceLock<EnvResult> = OnceLock::new();

/// The environment on library `path`; onnxruntime is loaded once per process, so the first call's library is
/// the one every later session uses.
fn environment(path: &Path) -> Result<&'static ort::environment::Environment> {
    let env = ENV.get_or_init(|| {
        let builder = ort::init_from(path).map_err(|e| {
            let msg = format!("could not load onnxruntime from {}", path.display());
            (msg, Some(Arc::new(e) as Arc<DynError>))
        })?;
        builder.with_name("kestrel").build().map_err(|e| {
            let msg = "could not create the onnxruntime environment".to_string();
            (msg, Some(Arc::new(e) as Arc<DynError>))
        })
    });
    env.as_ref().map_err(|(msg, source)| match source {
        Some(e) => Error::caused(msg.clone(), e.clone()),
        None => Error::Other(msg.clone()),
    })
}

/// A model in an onnxruntime session.
pub struct OrtBackend {
    session: Session,
    input_name: String,
    shape: Vec<Option<usize>>,
}

impl std::fmt::Debug for OrtBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrtBackend")
            .field("input", &self.input_name)
            .field("shape", &self.shape)
            .finish()
    }
}

/// onnxruntime's session-builder errors carry the builder, which is not `Send`; the error's text is kept
/// as the source instead.
fn ort_err(path: &Path, what: &str, e: impl std::fmt::Display) -> Error {
    Error::caused(
        format!("{}: onnxruntime could not {what}", path.display()),
        e.to_string(),
    )
}

impl OrtBackend {
    /// Opens `path` in a session with `threads` intra-op threads, on onnxruntime's library `library` (see
    /// [`super::select`]).
    pub fn load(path: &Path, shape: &InputShape, threads: usize, library: &Path) -> Result<Self> {
        let env = environment(library)?;
        let session = Session::builder(env)
            .map_err(|e| ort_err(path, "create a session builder", e))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| ort_err(path, "set the optimisation level", e))?
            .with_intra_threads(threads.max(1))
            .map_err(|e| ort_err(path, "set the thread count", e))?
            .with_inter_threads(1)
            .map_err(|e| ort_err(path, "set the thread count", e))?
            .with_parallel_execution(false)
            .map_err(|e| ort_err(path, "select sequential execution", e))?
            .commit_from_file(path)
            .map_err(|e| ort_err(path, "load the model", e))?;
        let input = session
            .inputs()
            .first()
            .ok_or_else(|| ort_err(path, "find an input", "the model has none"))?;
        let declared: Vec<Option<usize>> = input
            .dtype()
            .tensor_shape()
            .map(|s| s.iter().map(|&d| (d > 0).then_some(d as usize)).collect())
            .unwrap_or_default();
        let resolved = shape.resolve(&declared, path)?;
        Ok(OrtBackend {
            input_name: input.name().to_string(),
            session,
            shape: resolved,
        })
    }
}

impl InferenceBackend for OrtBackend {
    fn name(&self) -> &'static str {
        "ort"
    }

    fn input_shape(&self) -> &[Option<usize>] {
        &self.shape
    }

    fn run(&mut self, input: &[f32], shape: &[usize], output: &mut Vec<f32>) -> Result<Vec<usize>> {
        let tensor = TensorRef::from_array_view((shape.to_vec(), input))
            .map_err(|e| Error::caused(format!("onnxruntime: input tensor {shape:?}"), e))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => tensor])
            .map_err(|e| Error::caused("onnxruntime inference failed", e))?;
        let (out_shape, data) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(|e| Error::caused("onnxruntime: model output is not f32", e))?;
        output.clear();
        output.extend_from_slice(data);
        Ok(out_shape.iter().map(|&d| d.max(0) as usize).collect())
    }
}

//! The default backend: `tract-onnx`, pure Rust, no system libraries.
//!
//! The model is specialised once at load: the input fact gets a concrete shape (or a symbolic batch only,
//! for re-identification), then `into_optimized` (operator fusion, layout choices, constant folding) and
//! `into_runnable`. One `SimpleState` is kept and reused, and the input
//! tensor's allocation is recovered after each run.

use std::path::Path;
use std::sync::Arc;

use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::{InferenceBackend, InputShape};
use crate::error::BoxError;
use crate::{Error, Result};

fn tract_err(path: &Path, what: &str, e: impl Into<BoxError>) -> Error {
    Error::caused(format!("{}: tract could not {what}", path.display()), e)
}

/// A model prepared by tract.
pub struct TractBackend {
    state: TypedSimpleState,
    shape: Vec<Option<usize>>,
    /// The input tensor of the last run, reused when tract has released it.
    input: Option<Tensor>,
}

impl std::fmt::Debug for TractBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TractBackend")
            .field("shape", &self.shape)
            .finish()
    }
}

/// The declared input dimensions of an ONNX model (`None` where symbolic), read with tract.
pub fn declared_input_shape(path: &Path) -> Result<Vec<Option<usize>>> {
    let model = tract_onnx::onnx()
        .model_for_path(path)
        .map_err(|e| tract_err(path, "read the ONNX model", e))?;
    declared(&model, path)
}

fn declared(model: &InferenceModel, path: &Path) -> Result<Vec<Option<usize>>> {
    let fact = model
        .input_fact(0)
        .map_err(|e| tract_err(path, "find the model input", e))?;
    Ok(fact
        .shape
        .dims()
        .map(|d| {
            d.concretize()
                .and_then(|t| t.as_i64())
                .filter(|&v| v > 0)
                .map(|v| v as usize)
        })
        .collect())
}

impl TractBackend {
    /// Loads and optimises `path` for input shape `shape` (`NCHW`; a `None` batch stays symbolic).
    ///
    /// `threads` above 1 is refused: this build of tract runs single-threaded (the `ort` backend takes
    /// `--threads`).
    pub fn load(path: &Path, shape: &InputShape, threads: usize) -> Result<Self> {
        if threads > 1 {
            return Err(Error::config(format!(
                "the tract backend runs on one thread; --threads {threads} needs --backend ort"
            )));
        }
        let mut model = tract_onnx::onnx()
            .model_for_path(path)
            .map_err(|e| tract_err(path, "read the ONNX model", e))?;
        let resolved = shape.resolve(&declared(&model, path)?, path)?;
        let dims: TVec<TDim> = resolved
            .iter()
            .map(|d| match d {
                Some(v) => TDim::from(*v as i64),
                None => model.symbols.sym("batch").into(),
            })
            .collect();
        model = model
            .with_input_fact(0, f32::fact(dims).into())
            .map_err(|e| tract_err(path, "set the input shape", e))?;
        let typed = model
            .into_optimized()
            .map_err(|e| tract_err(path, "optimise the model", e))?;
        let plan = typed
            .into_runnable()
            .map_err(|e| tract_err(path, "prepare the model", e))?;
        let state =
            TypedSimpleState::new(&plan).map_err(|e| tract_err(path, "create a session", e))?;
        Ok(TractBackend {
            state,
            shape: resolved,
            input: None,
        })
    }
}

impl InferenceBackend for TractBackend {
    fn name(&self) -> &'static str {
        "tract"
    }

    fn input_shape(&self) -> &[Option<usize>] {
        &self.shape
    }

    fn run(&mut self, input: &[f32], shape: &[usize], output: &mut Vec<f32>) -> Result<Vec<usize>> {
        let mut tensor = match self.input.take() {
            Some(t) if t.shape() == shape => t,
            _ => Tensor::zero::<f32>(shape)
                .map_err(|e| Error::caused(format!("tract: input tensor {shape:?}"), e))?,
        };
        tensor
            .try_as_plain_ram_mut()
            .and_then(|mut v| {
                v.as_slice_mut::<f32>()?.copy_from_slice(input);
                Ok(())
            })
            .map_err(|e| Error::caused("tract: filling the input tensor", e))?;
        let arc = Arc::new(tensor);
        let result = self
            .state
            .run(tvec!(TValue::from_const(arc.clone())))
            .map_err(|e| Error::caused("tract inference failed", e));
        // Recover the input allocation when tract has let go of it.
        self.input = Arc::try_unwrap(arc).ok();
        let outputs = result?;
        let out = outputs
            .first()
            .ok_or_else(|| Error::Other("tract: the model produced no output".into()))?;
        let plain = out
            .try_as_plain_ram()
            .map_err(|e| Error::caused("tract: model output", e))?;
        let view = plain
            .as_slice::<f32>()
            .map_err(|e| Error::caused("tract: model output is not f32", e))?;
        output.clear();
        output.extend_from_slice(view);
        Ok(out.shape().to_vec())
    }
}

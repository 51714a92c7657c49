//! `kestrel.LookBack`: the library's look-back loop ([`LiveTracker`]) stepped frame by frame from a Python
//! camera loop, with the detector's answers handed in from any thread. The frame step (grey conversion,
//! pyramid, flow, association) runs with the GIL released; handing in an answer only queues it, so a
//! detector thread never waits for a frame step.
//!
//! `update` is one [`LiveTracker::step`]: it reads frame `k` (motion from the previous frame), applies
//! every answer queued since the last call (in the order they came), marks `k` as handed to the detector
//! when asked, and returns frame `k`'s tracks.

use crate::{Floats, int_array, param_text, read_detections, track_rows};
use kestrel::Detection;
use kestrel::flow::GrayImage;
use kestrel::flow::gray::luma;
use kestrel::lookback::{LOOKBACK_KEYS, LiveTracker, LookbackParams, MAX_SKIP, Mode};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

struct Inner {
    live: LiveTracker,
    /// The frame being read, grey.
    gray: GrayImage,
    /// The frames' (height, width), fixed by the first.
    shape: Option<(usize, usize)>,
}

/// Answers handed in and not applied yet, in the order they came.
#[derive(Default)]
struct Mailbox {
    answers: Vec<(usize, Vec<Detection>)>,
}

/// The look-back pipeline (the package's `kestrel.LookBack`).
#[pyclass(module = "kestrel._kestrel", name = "LookBack", subclass)]
pub struct PyLookBack {
    mode: Mode,
    params: LookbackParams,
    max_lag: usize,
    inner: Mutex<Inner>,
    mailbox: Mutex<Mailbox>,
    /// Frames read, readable without waiting for a frame step (`detections` checks against it).
    frames_read: std::sync::atomic::AtomicUsize,
}

fn poisoned<T>(_: T) -> PyErr {
    PyValueError::new_err("the look-back pipeline was poisoned by an earlier panic")
}

#[pymethods]
impl PyLookBack {
    /// `LookBack(mode, frame_rate, max_lag, params)`: see the package's class.
    #[new]
    #[pyo3(signature = (mode = "lookback-plus", frame_rate = 30.0, max_lag = 10, params = None))]
    fn new(
        mode: &str,
        frame_rate: f64,
        max_lag: usize,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mode: Mode = mode
            .parse()
            .map_err(|e: kestrel::Error| PyValueError::new_err(e.to_string()))?;
        if mode == Mode::InterpDelayed {
            // It emits a frame only once the answer after it is in: no tracks "from every frame at once".
            return Err(PyValueError::new_err(
                "mode: interp-delayed outputs frames late (it waits for the next answer); a camera loop \
                 needs a mode that answers every frame at once",
            ));
        }
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(PyValueError::new_err(format!(
                "frame_rate: expected a positive number, found {frame_rate}"
            )));
        }
        let mut p = LookbackParams::default();
        if let Some(params) = params {
            for (k, v) in params.iter() {
                let key: String = k.extract()?;
                p.set(&key, &param_text(&key, &v)?)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
            }
        }
        if max_lag > p.history || max_lag > MAX_SKIP as usize {
            return Err(PyValueError::new_err(format!(
                "max_lag: expected at most the motion log's history ({}) frames, found {max_lag}",
                p.history.min(MAX_SKIP as usize)
            )));
        }
        let live = LiveTracker::new(mode, p.clone(), frame_rate, max_lag)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyLookBack {
            mode,
            max_lag,
            inner: Mutex::new(Inner {
                live,
                gray: GrayImage::new(),
                shape: None,
            }),
            params: p,
            mailbox: Mutex::new(Mailbox::default()),
            frames_read: std::sync::atomic::AtomicUsize::new(0),
        })
    }

    /// The mode's name.
    #[getter]
    fn mode(&self) -> &'static str {
        self.mode.name()
    }

    /// Frames read so far (the index the next `update` gives its frame).
    #[getter]
    fn frames_read(&self) -> usize {
        self.frames_read.load(std::sync::atomic::Ordering::Acquire)
    }

    /// The oldest lag, in frames, an answer is marched through the cached frames exactly.
    #[getter]
    fn max_lag(&self) -> usize {
        self.max_lag
    }

    /// Every look-back parameter's current value, as text.
    #[getter]
    fn params(&self) -> Vec<(String, String)> {
        LOOKBACK_KEYS
            .iter()
            .map(|(k, _, _)| (k.to_string(), self.params.get(k).unwrap_or_default()))
            .collect()
    }

    /// One frame, `(H, W, 3)` uint8 RGB: its index is `frames_read` before the call. Applies the answers
    /// handed in since the last call, marks the frame as handed to the detector when `offered`, and
    /// returns the frame's tracks as `(M, 8)` rows (as the trackers' `update`; detection index -1).
    #[pyo3(signature = (frame, offered = false))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        frame: PyReadonlyArray3<'py, u8>,
        offered: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = frame.as_array();
        let (h, w, c) = a.dim();
        if c != 3 || h == 0 || w == 0 {
            return Err(PyValueError::new_err(format!(
                "frame: expected shape (H, W, 3) with H, W > 0, found ({h}, {w}, {c})"
            )));
        }
        // A copy taken under the GIL: the array may change once it is released.
        let rgb: Vec<u8> = match a.as_slice() {
            Some(s) => s.to_vec(),
            None => a.iter().copied().collect(),
        };
        let rows = py.detach(|| -> PyResult<_> {
            let mut guard = self.inner.lock().map_err(poisoned)?;
            let inner = &mut *guard;
            if let Some((h0, w0)) = inner.shape {
                if (h0, w0) != (h, w) {
                    return Err(PyValueError::new_err(format!(
                        "frame: expected the first frame's shape ({h0}, {w0}, 3), found ({h}, {w}, 3)"
                    )));
                }
            }
            inner.shape = Some((h, w));
            let k = inner.live.frames_read();
            let gray = &mut inner.gray;
            (gray.width, gray.height) = (w, h);
            gray.data.clear();
            gray.data
                .extend(rgb.chunks_exact(3).map(|p| luma(p[0], p[1], p[2])));
            let answers = std::mem::take(&mut self.mailbox.lock().map_err(poisoned)?.answers);
            let tracks = inner
                .live
                .step(
                    &inner.gray,
                    offered,
                    answers.iter().map(|(j, d)| (*j, d.as_slice())),
                )
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            self.frames_read
                .store(k + 1, std::sync::atomic::Ordering::Release);
            Ok(track_rows(tracks))
        })?;
        Ok(rows.into_pyarray(py))
    }

    /// The detector's answer for frame `frame_index` (a frame already read), from any thread: boxes
    /// `(N, 4)` x1, y1, x2, y2, `scores` `(N,)`, `classes` `(N,)` or None. It is applied at the next
    /// `update`, marched from its frame to that one.
    #[pyo3(signature = (frame_index, xyxy, scores, classes = None))]
    fn detections(
        &self,
        frame_index: usize,
        xyxy: &Bound<'_, PyAny>,
        scores: &Bound<'_, PyAny>,
        classes: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let read = self.frames_read();
        if frame_index >= read {
            return Err(PyValueError::new_err(format!(
                "frame_index: {frame_index} is not a frame read yet ({read} read)"
            )));
        }
        let xyxy = Floats::<numpy::Ix2>::extract(xyxy, "xyxy")?;
        let scores = Floats::<numpy::Ix1>::extract(scores, "scores")?;
        let classes = classes.map(|c| int_array(c, "classes")).transpose()?;
        let mut dets = Vec::new();
        read_detections(&xyxy, &scores, classes.as_ref(), None, None, &mut dets)?;
        self.mailbox
            .lock()
            .map_err(poisoned)?
            .answers
            .push((frame_index, dets));
        Ok(())
    }

    /// Frame `frame_index`, offered to the detector, was replaced by a newer frame before the detector
    /// took it (a one-frame mailbox), so no answer for it will come.
    fn withdrawn(&self, frame_index: usize) -> PyResult<()> {
        self.inner
            .lock()
            .map_err(poisoned)?
            .live
            .withdraw(frame_index);
        Ok(())
    }

    /// Forgets every track, frame and pending answer (a new stream); frame indices restart at 0.
    fn reset(&self) -> PyResult<()> {
        let mut inner = self.inner.lock().map_err(poisoned)?;
        inner.live.reset();
        inner.shape = None;
        self.mailbox.lock().map_err(poisoned)?.answers.clear();
        self.frames_read
            .store(0, std::sync::atomic::Ordering::Release);
        Ok(())
    }
}

/// The look-back parameters: `(name, type, documentation)`.
#[pyfunction]
pub fn lookback_param_defs() -> Vec<(&'static str, &'static str, &'static str)> {
    LOOKBACK_KEYS.to_vec()
}

/// An image file decoded by kestrel's frame reader (the pixels `kestrel lookback` and `kestrel track`
/// see) as an `(H, W, 3)` uint8 RGB array.
#[pyfunction]
pub fn read_frame<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let img = py
        .detach(|| kestrel::io::frames::load_rgb(&path))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let arr = numpy::ndarray::Array3::from_shape_vec((h, w, 3), img.into_raw())
        .expect("3 samples per pixel");
    Ok(arr.into_pyarray(py))
}

//! The `kestrel._kestrel` extension module: a thin binding of the kestrel library for the `kestrel` Python
//! package (python/kestrel). Everything here converts and validates; the tracking and scoring are the
//! library's own.
//!
//! The trackers are one Python-visible class, [`PyTracker`], built from a tracker name and keyword
//! parameters; the package's `ByteTrack`, `SORT`, ... subclasses only fix the name. Parameters go through
//! `trackers::params` (`TrackerConfig::set`), so a new parameter, its range check and its default need no
//! change here, and a new tracker is one line in [`kind_by_name`].

use kestrel::eval::{Benchmark, SequenceList, SplitConfig, SplitRules, evaluate_split};
use kestrel::flow::Transform;
use kestrel::trackers::{
    Best, BotSort, ByteTrack, CenterTrack, DeepSort, OcSort, Sort, Tracker, TrackerConfig,
    TrackerKind,
};
use kestrel::{BBox, Detection};
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyString};
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

mod lookback;

/// Every tracker the binding knows, by the name `kestrel track --tracker` takes.
const KINDS: [TrackerKind; 8] = [
    TrackerKind::Sort,
    TrackerKind::ByteTrack,
    TrackerKind::OcSort,
    TrackerKind::CenterTrack,
    TrackerKind::BotSort,
    TrackerKind::DeepSort,
    TrackerKind::StrongSort,
    TrackerKind::Best,
];

fn kind_by_name(name: &str) -> PyResult<TrackerKind> {
    KINDS.into_iter().find(|k| k.name() == name).ok_or_else(|| {
        let known: Vec<&str> = KINDS.iter().map(|k| k.name()).collect();
        PyValueError::new_err(format!(
            "unknown tracker {name:?}; known: {}",
            known.join(", ")
        ))
    })
}

/// A Python value as the text `TrackerConfig::set` parses (the `--set key=value` syntax), so that the
/// library's own parser and range checks decide; `None` is `none` (an optional limit switched off).
pub(crate) fn param_text(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_none() {
        Ok("none".into())
    } else if v.is_instance_of::<PyBool>() {
        Ok(if v.extract::<bool>()? {
            "true"
        } else {
            "false"
        }
        .into())
    } else if v.is_instance_of::<PyInt>() {
        Ok(v.str()?.to_string())
    } else if v.is_instance_of::<PyFloat>() {
        // Rust's shortest round-trip form: the parsed value is the float given.
        Ok(format!("{}", v.extract::<f64>()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(v.extract::<String>()?)
    } else {
        Err(PyValueError::new_err(format!(
            "parameter `{key}`: expected a number, a bool or None, found {}",
            v.get_type().name()?
        )))
    }
}

/// The parameters of tracker `name`: `(name, type, default, documentation)` in declaration order.
#[pyfunction]
fn param_defs(name: &str) -> PyResult<Vec<(String, String, String, String)>> {
    let cfg = TrackerConfig::defaults(kind_by_name(name)?);
    Ok(defs_of(&cfg)
        .iter()
        .map(|d| {
            (
                d.name.to_string(),
                d.kind.to_string(),
                d.default.to_string(),
                d.doc.trim().to_string(),
            )
        })
        .collect())
}

fn defs_of(cfg: &TrackerConfig) -> &'static [kestrel::trackers::params::ParamDef] {
    use kestrel::trackers::params::Params;
    match cfg {
        TrackerConfig::Sort(_) => kestrel::trackers::SortParams::DEFS,
        TrackerConfig::ByteTrack(_) => kestrel::trackers::ByteTrackParams::DEFS,
        TrackerConfig::OcSort(_) => kestrel::trackers::OcSortParams::DEFS,
        TrackerConfig::CenterTrack(_) => kestrel::trackers::CenterTrackParams::DEFS,
        TrackerConfig::DeepSort(_) => kestrel::trackers::DeepSortParams::DEFS,
        TrackerConfig::StrongSort(_) => kestrel::trackers::StrongSortParams::DEFS,
        TrackerConfig::BotSort(_) => kestrel::trackers::BotSortParams::DEFS,
        TrackerConfig::Best(_) => kestrel::trackers::BestParams::DEFS,
        TrackerConfig::PerClass(inner) => defs_of(inner),
    }
}

/// The current value of parameter `k` of `cfg`, as text.
fn param_value(cfg: &TrackerConfig, k: &str) -> Option<String> {
    use kestrel::trackers::params::Params;
    match cfg {
        TrackerConfig::Sort(p) => p.get(k),
        TrackerConfig::ByteTrack(p) => p.get(k),
        TrackerConfig::OcSort(p) => p.get(k),
        TrackerConfig::CenterTrack(p) => p.get(k),
        TrackerConfig::DeepSort(p) => p.get(k),
        TrackerConfig::StrongSort(p) => p.get(k),
        TrackerConfig::BotSort(p) => p.get(k),
        TrackerConfig::Best(p) => p.get(k),
        TrackerConfig::PerClass(inner) => param_value(inner, k),
    }
}

/// The tracker names, in the CLI's order.
#[pyfunction]
fn tracker_names() -> Vec<&'static str> {
    KINDS.iter().map(|k| k.name()).collect()
}

/// The tracker itself, by its concrete type so that its whole state serialises (pickling); a
/// `Box<dyn Tracker>` could not.
///
/// One per Python tracker, inside its object: the variants' sizes differ, but boxing them would only add
/// an indirection.
#[allow(clippy::large_enum_variant)]
#[derive(Serialize, Deserialize)]
enum Engine {
    Sort(Sort),
    ByteTrack(ByteTrack),
    OcSort(OcSort),
    CenterTrack(CenterTrack),
    BotSort(BotSort),
    Best(Best),
    /// DeepSORT and StrongSORT (one type, two settings).
    DeepSort(DeepSort),
}

impl Engine {
    /// A fresh tracker of `cfg`, as `TrackerConfig::build` makes it.
    fn new(cfg: &TrackerConfig) -> PyResult<Engine> {
        Ok(match cfg {
            TrackerConfig::Sort(p) => Engine::Sort(Sort::new(p.clone())),
            TrackerConfig::ByteTrack(p) => Engine::ByteTrack(ByteTrack::new(p.clone())),
            TrackerConfig::OcSort(p) => Engine::OcSort(OcSort::new(p.clone())),
            TrackerConfig::CenterTrack(p) => Engine::CenterTrack(CenterTrack::new(p.clone())),
            TrackerConfig::BotSort(p) => Engine::BotSort(BotSort::new(p.clone())),
            TrackerConfig::Best(p) => Engine::Best(Best::new(p.clone())),
            TrackerConfig::DeepSort(p) => Engine::DeepSort(DeepSort::new(p.clone())),
            TrackerConfig::StrongSort(p) => Engine::DeepSort(DeepSort::strongsort(p.clone())),
            // Per-class runs hold one boxed tracker per class, which does not serialise; the binding
            // offers no per-class option.
            TrackerConfig::PerClass(_) => {
                return Err(PyValueError::new_err(
                    "per-class tracking is not available from Python",
                ));
            }
        })
    }

    fn tracker(&mut self) -> &mut (dyn Tracker + Send) {
        match self {
            Engine::Sort(t) => t,
            Engine::ByteTrack(t) => t,
            Engine::OcSort(t) => t,
            Engine::CenterTrack(t) => t,
            Engine::BotSort(t) => t,
            Engine::Best(t) => t,
            Engine::DeepSort(t) => t,
        }
    }
}

/// What a pickled tracker holds: a format tag and the library version (a state only restores into the
/// kestrel that wrote it: the tracker structs are not a stable format), the configuration and the
/// tracker's whole state, in CBOR.
const STATE_FORMAT: &str = "kestrel-tracker-state/1";

/// The package version (the binding and the library are built together).
const VERSION: &str = env!("CARGO_PKG_VERSION");

#[derive(Serialize)]
struct StateOut<'a> {
    format: &'a str,
    version: &'a str,
    config: &'a TrackerConfig,
    engine: &'a Engine,
}

#[derive(Deserialize)]
struct StateIn {
    format: String,
    version: String,
    config: TrackerConfig,
    engine: Engine,
}

/// The format and version of a state, read before the rest so that a state from another kestrel is
/// named as such rather than failing somewhere inside the tracker.
#[derive(Deserialize)]
struct StateHeader {
    format: String,
    version: String,
}

struct Inner {
    tracker: Engine,
    /// The frame's detections, reused from call to call.
    dets: Vec<Detection>,
}

/// A kestrel tracker (the package's `ByteTrack`, `SORT`, ... subclass it with their name fixed).
#[pyclass(subclass, module = "kestrel._kestrel", name = "Tracker")]
struct PyTracker {
    config: TrackerConfig,
    /// A mutex makes the class shareable between threads (Python objects may be); it is never contended
    /// in single-threaded use.
    inner: Mutex<Inner>,
}

/// `v` when finite; else a ValueError naming the argument and the row.
#[inline]
fn check_finite(name: &str, i: usize, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(not_finite(name, i, v))
    }
}

/// The error of [`check_finite`], out of line: the check itself is inlined into the per-detection loop.
#[cold]
#[inline(never)]
fn not_finite(name: &str, i: usize, v: f64) -> PyErr {
    PyValueError::new_err(format!("{name}[{i}]: expected finite values, found {v}"))
}

#[pymethods]
impl PyTracker {
    /// `Tracker(name, params)`: tracker `name` with `params` (a dict of parameter name -> value) over its
    /// defaults. Unknown names and bad values raise ValueError naming the parameter.
    #[new]
    #[pyo3(signature = (name, params = None))]
    fn new(name: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut config = TrackerConfig::defaults(kind_by_name(name)?);
        if let Some(params) = params {
            for (k, v) in params.iter() {
                let key: String = k.extract()?;
                let text = param_text(&key, &v)?;
                config
                    .set(&key, &text)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
            }
        }
        let tracker = Engine::new(&config)?;
        Ok(PyTracker {
            config,
            inner: Mutex::new(Inner {
                tracker,
                dets: Vec::new(),
            }),
        })
    }

    /// The tracker's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.config.kind().name()
    }

    /// Whether the tracker compares appearance (its `update` needs `embeddings`).
    #[getter]
    fn needs_embeddings(&self) -> bool {
        self.config.kind().needs_embeddings()
    }

    /// Every parameter's current value, as text (the `--set` syntax).
    #[getter]
    fn params(&self) -> Vec<(String, String)> {
        defs_of(&self.config)
            .iter()
            .map(|d| {
                (
                    d.name.to_string(),
                    param_value(&self.config, d.name).unwrap_or_default(),
                )
            })
            .collect()
    }

    /// One frame's detections in, that frame's tracks out.
    ///
    /// `xyxy` (N, 4) boxes x1, y1, x2, y2 in pixels; `scores` (N,); `classes` (N,) integer class
    /// indices or None; `embeddings` (N, D) appearance features (DeepSORT / StrongSORT, and BoT-SORT's
    /// re-identification when given) or None; `warp` the camera motion from the previous frame to this
    /// one, a (2, 3) affine or (3, 3) matrix mapping the previous frame's pixels to this frame's (a row of
    /// BoT-SORT's GMC files), or None for none; only BoT-SORT uses it.
    /// Returns a new (M, 8) float64 array: x1, y1, x2, y2, id, score, class (-1 without classes), and the
    /// index of the detection that updated the track in this frame (-1 when it coasted).
    ///
    /// float64 and float32 arrays (any layout) are read in place, without a copy; other array-likes
    /// (lists, integer arrays) are converted first. The call holds the GIL: a frame takes microseconds,
    /// less than handing the GIL over and taking it back costs a thread waiting for it.
    #[pyo3(signature = (xyxy, scores, classes = None, embeddings = None, warp = None))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        xyxy: &Bound<'py, PyAny>,
        scores: &Bound<'py, PyAny>,
        classes: Option<&Bound<'py, PyAny>>,
        embeddings: Option<&Bound<'py, PyAny>>,
        warp: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        // Converted in the order the package's Python wrapper did, so that a frame with several bad
        // arguments names the same one first.
        let xyxy = Floats::<numpy::Ix2>::extract(xyxy, "xyxy")?;
        let scores = Floats::<numpy::Ix1>::extract(scores, "scores")?;
        let classes = classes.map(|c| int_array(c, "classes")).transpose()?;
        let embeddings = embeddings
            .map(|e| f32_array2(e, "embeddings"))
            .transpose()?;
        let warp = warp
            .map(|w| f64_array::<numpy::Ix2>(w, "warp"))
            .transpose()?
            .map(|w| transform_of(&w))
            .transpose()?;
        let needs = self
            .config
            .kind()
            .needs_embeddings()
            .then(|| self.config.kind().name());
        let mut guard = self
            .inner
            .lock()
            .map_err(|_| PyValueError::new_err("the tracker was poisoned by an earlier panic"))?;
        let inner = &mut *guard;
        read_detections(
            &xyxy,
            &scores,
            classes.as_ref(),
            embeddings.as_ref(),
            needs,
            &mut inner.dets,
        )?;
        let tracker = inner.tracker.tracker();
        let tracks = match &warp {
            Some(w) => tracker.update_with_motion(&inner.dets, w),
            None => tracker.update(&inner.dets),
        };
        Ok(track_array(py, tracks))
    }

    /// The tracker's whole state (parameters, tracks, counters) as bytes, for pickling: a tracker
    /// restored from them with `_set_state` continues exactly as this one would.
    fn _get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let guard = self
            .inner
            .lock()
            .map_err(|_| PyValueError::new_err("the tracker was poisoned by an earlier panic"))?;
        let state = StateOut {
            format: STATE_FORMAT,
            version: VERSION,
            config: &self.config,
            engine: &guard.tracker,
        };
        let mut bytes = Vec::new();
        ciborium::into_writer(&state, &mut bytes).map_err(|e| {
            PyTypeError::new_err(format!(
                "kestrel {} tracker: cannot serialise its state: {e}",
                self.config.kind().name()
            ))
        })?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Replaces this tracker with the one `_get_state` saved. A state written by another kestrel
    /// version, or not a tracker state at all, raises ValueError.
    fn _set_state(&mut self, state: &[u8]) -> PyResult<()> {
        let bad =
            |what: String| PyValueError::new_err(format!("not a kestrel tracker state: {what}"));
        let header: StateHeader = ciborium::from_reader(state).map_err(|e| bad(e.to_string()))?;
        if header.format != STATE_FORMAT {
            return Err(bad(format!(
                "format {:?}, expected {STATE_FORMAT:?}",
                header.format
            )));
        }
        if header.version != VERSION {
            return Err(PyValueError::new_err(format!(
                "this tracker state was written by kestrel {}, this is kestrel {}: restore it with \
                 the same version",
                header.version, VERSION
            )));
        }
        let s: StateIn = ciborium::from_reader(state).map_err(|e| bad(e.to_string()))?;
        debug_assert_eq!(
            (s.format.as_str(), s.version.as_str()),
            (STATE_FORMAT, VERSION)
        );
        self.config = s.config;
        self.inner = Mutex::new(Inner {
            tracker: s.engine,
            dets: Vec::new(),
        });
        Ok(())
    }

    /// Forgets every track and restarts identities, as a fresh tracker.
    fn reset(&self) -> PyResult<()> {
        let mut guard = self
            .inner
            .lock()
            .map_err(|_| PyValueError::new_err("the tracker was poisoned by an earlier panic"))?;
        guard.tracker.tracker().reset();
        Ok(())
    }
}

/// Tracks as the `(M, 8)` rows `update` returns: x1, y1, x2, y2, id, score, class, detection index (-1
/// for none). The look-back pipeline builds them without the GIL and hands them over afterwards.
pub(crate) fn track_rows(tracks: &[kestrel::Track]) -> Array2<f64> {
    let mut out = Vec::with_capacity(tracks.len() * 8);
    for t in tracks {
        out.extend_from_slice(&track_row(t));
    }
    Array2::from_shape_vec((tracks.len(), 8), out).expect("8 values per track")
}

/// One track as a row of [`track_rows`].
fn track_row(t: &kestrel::Track) -> [f64; 8] {
    let b = &t.bbox;
    [
        b.x1,
        b.y1,
        b.x2,
        b.y2,
        t.id as f64,
        t.score,
        t.class as f64,
        t.det_index.map_or(-1.0, f64::from),
    ]
}

/// The rows of [`track_rows`] written straight into a new numpy array: one numpy allocation and no Rust
/// buffer in between (an owned `Array2` handed to numpy costs a Rust allocation and a keep-alive object
/// besides).
fn track_array<'py>(py: Python<'py>, tracks: &[kestrel::Track]) -> Bound<'py, PyArray2<f64>> {
    // SAFETY: `new` leaves the values uninitialised; every one is written below before the array is
    // returned, and no other reference to it exists until then.
    let arr = unsafe { PyArray2::<f64>::new(py, [tracks.len(), 8], false) };
    // SAFETY: the array was just created, C-contiguous, and is not shared (see above).
    let out = unsafe { arr.as_slice_mut() }.expect("a new C-order array is contiguous");
    for (row, t) in out.chunks_exact_mut(8).zip(tracks) {
        row.copy_from_slice(&track_row(t));
    }
    arr
}

/// A float array argument, borrowed from Python as it came when it is float64 or float32 (f32 widens
/// to f64 exactly, so both give the tracker the same values); anything else went through the package's
/// `kestrel._array` first (lists, integer arrays, empty frames given as `[]`), which converts or names
/// what is wrong.
pub(crate) enum Floats<'py, D: numpy::ndarray::Dimension> {
    F64(numpy::PyReadonlyArray<'py, f64, D>),
    F32(numpy::PyReadonlyArray<'py, f32, D>),
}

impl<'py, D: numpy::ndarray::Dimension> Floats<'py, D> {
    /// `obj` as `ndim` dimensions of float64 or float32 (argument `name`).
    pub(crate) fn extract(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        if let Ok(a) = obj.cast::<numpy::PyArray<f64, D>>() {
            return Ok(Floats::F64(readonly(a, name)?));
        }
        if let Ok(a) = obj.cast::<numpy::PyArray<f32, D>>() {
            return Ok(Floats::F32(readonly(a, name)?));
        }
        let a = coerce(obj, name, "float64", D::NDIM.unwrap_or(0))?;
        Ok(Floats::F64(readonly(cast_array(&a, name)?, name)?))
    }
}

/// An int64 `(N,)` argument: as it came, or through `kestrel._array` (other integer dtypes, floats
/// holding integers, lists).
pub(crate) fn int_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<PyReadonlyArray1<'py, i64>> {
    if let Ok(a) = obj.cast::<PyArray1<i64>>() {
        return readonly(a, name);
    }
    let a = coerce(obj, name, "int64", 1)?;
    readonly(cast_array(&a, name)?, name)
}

/// An `(N, D)` float32 argument (embeddings): as it came, or through `kestrel._array`.
fn f32_array2<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArray2<'py, f32>> {
    if let Ok(a) = obj.cast::<PyArray2<f32>>() {
        return readonly(a, name);
    }
    let a = coerce(obj, name, "float32", 2)?;
    readonly(cast_array(&a, name)?, name)
}

/// A float64 argument of `D` dimensions (the camera motion): as it came, or through `kestrel._array`.
fn f64_array<'py, D: numpy::ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<numpy::PyReadonlyArray<'py, f64, D>> {
    if let Ok(a) = obj.cast::<numpy::PyArray<f64, D>>() {
        return readonly(a, name);
    }
    let a = coerce(obj, name, "float64", D::NDIM.unwrap_or(0))?;
    readonly(cast_array(&a, name)?, name)
}

/// A read-only view of `a`, or a ValueError naming argument `name` while Rust code elsewhere holds it
/// writable.
fn readonly<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &Bound<'py, numpy::PyArray<T, D>>,
    name: &str,
) -> PyResult<numpy::PyReadonlyArray<'py, T, D>> {
    a.try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// `a`, which `kestrel._array` made, as the array type it promises.
fn cast_array<'a, 'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a Bound<'py, PyAny>,
    name: &str,
) -> PyResult<&'a Bound<'py, numpy::PyArray<T, D>>> {
    a.cast::<numpy::PyArray<T, D>>()
        .map_err(|e| PyTypeError::new_err(format!("{name}: kestrel._array returned {e}")))
}

/// The package's `kestrel._array(obj, name, np.<dtype>, ndim)`: the one place where array-likes are
/// converted and their dtype and dimensions checked, with its messages.
fn coerce<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    dtype: &str,
    ndim: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let np = py.import("numpy")?;
    py.import("kestrel")?
        .getattr("_array")?
        .call1((obj, name, np.getattr(dtype)?, ndim))
}

/// One frame's detections from the arrays `update` takes, checked (shapes, finite values, boxes with
/// x1 <= x2 and y1 <= y2) into `out`; `needs_embeddings` names a tracker that requires them.
pub(crate) fn read_detections(
    xyxy: &Floats<'_, numpy::Ix2>,
    scores: &Floats<'_, numpy::Ix1>,
    classes: Option<&PyReadonlyArray1<'_, i64>>,
    embeddings: Option<&PyReadonlyArray2<'_, f32>>,
    needs_embeddings: Option<&str>,
    out: &mut Vec<Detection>,
) -> PyResult<()> {
    let classes = classes.map(|c| c.as_array());
    let embeddings = embeddings.map(|e| e.as_array());
    let extra = Extra {
        classes,
        embeddings,
        needs_embeddings,
    };
    // One monomorphic loop per dtype pair: the values are read in place, widened to f64 as they go.
    match (xyxy, scores) {
        (Floats::F64(b), Floats::F64(s)) => fill(b.as_array(), s.as_array(), &extra, out),
        (Floats::F64(b), Floats::F32(s)) => fill(b.as_array(), s.as_array(), &extra, out),
        (Floats::F32(b), Floats::F64(s)) => fill(b.as_array(), s.as_array(), &extra, out),
        (Floats::F32(b), Floats::F32(s)) => fill(b.as_array(), s.as_array(), &extra, out),
    }
}

/// The optional per-detection arrays of [`read_detections`].
struct Extra<'a, 'n> {
    classes: Option<numpy::ndarray::ArrayView1<'a, i64>>,
    embeddings: Option<numpy::ndarray::ArrayView2<'a, f32>>,
    needs_embeddings: Option<&'n str>,
}

fn fill<B, S>(
    boxes: numpy::ndarray::ArrayView2<'_, B>,
    scores: numpy::ndarray::ArrayView1<'_, S>,
    extra: &Extra<'_, '_>,
    out: &mut Vec<Detection>,
) -> PyResult<()>
where
    B: Copy + Into<f64>,
    S: Copy + Into<f64>,
{
    let n = boxes.nrows();
    if boxes.ncols() != 4 {
        return Err(PyValueError::new_err(format!(
            "xyxy: expected shape (N, 4), found ({n}, {})",
            boxes.ncols()
        )));
    }
    if scores.len() != n {
        return Err(PyValueError::new_err(format!(
            "scores: expected shape ({n},) to match xyxy, found ({},)",
            scores.len()
        )));
    }
    if let Some(c) = &extra.classes {
        if c.len() != n {
            return Err(PyValueError::new_err(format!(
                "classes: expected shape ({n},) to match xyxy, found ({},)",
                c.len()
            )));
        }
    }
    if let Some(e) = &extra.embeddings {
        if e.nrows() != n {
            return Err(PyValueError::new_err(format!(
                "embeddings: expected shape ({n}, D) to match xyxy, found ({}, {})",
                e.nrows(),
                e.ncols()
            )));
        }
    } else if let (Some(name), true) = (extra.needs_embeddings, n > 0) {
        return Err(PyValueError::new_err(format!(
            "{name} compares appearance: update needs embeddings of shape (N, D)"
        )));
    }
    out.clear();
    out.reserve(n);
    // C-ordered boxes (what detectors and numpy give) as one slice of 4-value chunks; other layouts
    // (a transposed or sliced view) row by row.
    let contiguous = boxes.as_slice();
    for i in 0..n {
        let b: [f64; 4] = match contiguous {
            Some(s) => {
                let r = &s[4 * i..4 * i + 4];
                [r[0].into(), r[1].into(), r[2].into(), r[3].into()]
            }
            None => [0, 1, 2, 3].map(|j| boxes[[i, j]].into()),
        };
        for v in b {
            check_finite("xyxy", i, v)?;
        }
        if b[2] < b[0] || b[3] < b[1] {
            return Err(PyValueError::new_err(format!(
                "xyxy[{i}]: expected x1 <= x2 and y1 <= y2, found {b:?} (negative width or height)"
            )));
        }
        let score = check_finite("scores", i, scores[i].into())?;
        let class = match &extra.classes {
            Some(c) => i32::try_from(c[i]).map_err(|_| {
                PyValueError::new_err(format!("classes[{i}]: {} is out of range", c[i]))
            })?,
            None => -1,
        };
        let embedding = match &extra.embeddings {
            Some(e) => {
                let row: Vec<f32> = e.row(i).to_vec();
                if row.iter().any(|x| !x.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "embeddings[{i}]: expected finite values"
                    )));
                }
                Some(row)
            }
            None => None,
        };
        out.push(Detection {
            bbox: BBox::new(b[0], b[1], b[2], b[3]),
            score,
            class,
            embedding,
        });
    }
    Ok(())
}

/// A camera motion given as a `(2, 3)` affine or `(3, 3)` homogeneous matrix.
fn transform_of(w: &PyReadonlyArray2<'_, f64>) -> PyResult<Transform> {
    let a = w.as_array();
    let shape = (a.nrows(), a.ncols());
    if !(shape == (2, 3) || shape == (3, 3)) {
        return Err(PyValueError::new_err(format!(
            "warp: expected shape (2, 3) or (3, 3), found {shape:?}"
        )));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err("warp: expected finite values"));
    }
    let row = |i: usize| [a[[i, 0]], a[[i, 1]], a[[i, 2]]];
    Ok(if shape == (2, 3) {
        Transform::affine([row(0), row(1)])
    } else {
        Transform {
            m: [row(0), row(1), row(2)],
        }
    })
}

/// Scores a MOTChallenge split as TrackEval does: `gt_dir/<SEQ>/gt/gt.txt` (+ `seqinfo.ini`) against
/// `results_dir/<SEQ>.txt`; `sequences` None scores those with a result file; `threads` 0 uses every core
/// (1 in worker processes that each have a core). Returns the JSON text of
/// `SplitResults::to_json` (the package parses it).
#[pyfunction]
#[pyo3(signature = (gt_dir, results_dir, benchmark = "MOT17", sequences = None, threads = 0))]
fn eval_mot_json(
    py: Python<'_>,
    gt_dir: std::path::PathBuf,
    results_dir: std::path::PathBuf,
    benchmark: &str,
    sequences: Option<Vec<String>>,
    threads: usize,
) -> PyResult<String> {
    let bench = Benchmark::parse(benchmark).ok_or_else(|| {
        PyValueError::new_err(format!(
            "benchmark: expected MOT15, MOT16, MOT17 or MOT20, found {benchmark:?}"
        ))
    })?;
    let mut cfg = SplitConfig::new(SplitRules::Mot(bench), gt_dir, results_dir);
    cfg.sequences = match sequences {
        Some(names) => SequenceList::Names(names),
        None => SequenceList::Results,
    };
    cfg.threads = threads;
    let res = py
        .detach(|| evaluate_split(&cfg))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(res.to_json().to_string())
}

/// Scores a single-target result as `kestrel eval otb` does: `gt` an OTB `groundtruth_rect.txt`,
/// `result` OTB lines or MOTChallenge rows (reduced per frame to the box with the highest IoU with the
/// ground truth). Returns the JSON text of the CLI's `--json` (the metrics and `ncd_threshold`) and the
/// reader's note (rows past the ground truth, too few rows) if any.
#[pyfunction]
#[pyo3(signature = (gt, result, ncd_threshold = 0.5))]
fn eval_otb_json(
    py: Python<'_>,
    gt: std::path::PathBuf,
    result: std::path::PathBuf,
    ncd_threshold: f64,
) -> PyResult<(String, Option<String>)> {
    if !(ncd_threshold.is_finite() && ncd_threshold >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "ncd_threshold: expected a finite value >= 0, found {ncd_threshold}"
        )));
    }
    let (metrics, note) = py
        .detach(|| -> kestrel::error::Result<_> {
            let gt = kestrel::io::otb::read_otb(&gt)?;
            let result = kestrel::eval::otb::read_otb_result(&result, &gt)?;
            Ok((
                kestrel::eval::otb::evaluate_otb(&gt, &result.boxes, ncd_threshold),
                result.note,
            ))
        })
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut v = serde_json::to_value(metrics).map_err(|e| PyValueError::new_err(e.to_string()))?;
    v["ncd_threshold"] = serde_json::json!(ncd_threshold);
    Ok((v.to_string(), note))
}

/// The extension module.
#[pymodule]
fn _kestrel(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTracker>()?;
    m.add_class::<lookback::PyLookBack>()?;
    m.add_function(wrap_pyfunction!(lookback::read_frame, m)?)?;
    m.add_function(wrap_pyfunction!(lookback::lookback_param_defs, m)?)?;
    m.add_function(wrap_pyfunction!(param_defs, m)?)?;
    m.add_function(wrap_pyfunction!(tracker_names, m)?)?;
    m.add_function(wrap_pyfunction!(eval_mot_json, m)?)?;
    m.add_function(wrap_pyfunction!(eval_otb_json, m)?)?;
    Ok(())
}

"""kestrel: multi-object tracking and TrackEval-exact evaluation, from Rust.

Trackers take one frame's detections as numpy arrays and return that frame's tracks::

    import numpy as np, kestrel
    tracker = kestrel.ByteTrack(track_thresh=0.6)
    rows = tracker.update(xyxy, scores)          # (M, 8): x1, y1, x2, y2, id, score, class, det_index

Parameters are the reference implementations' names; ``kestrel.param_defs("bytetrack")`` lists them with
their types, defaults and documentation. Bad values raise ``ValueError`` naming the parameter.

Trackers pickle with their whole state (tracks, Kalman filters, identity counters), so a stream can move
to another process or machine mid-sequence and continue with exactly the output it would have had; the
state restores only into the same kestrel version.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Optional, Sequence

import numpy as np

from . import _kestrel
from ._kestrel import lookback_param_defs, param_defs, read_frame, tracker_names

__all__ = [
    "Tracker",
    "SORT",
    "ByteTrack",
    "OCSORT",
    "CenterTrack",
    "BoTSORT",
    "DeepSORT",
    "StrongSORT",
    "Best",
    "param_defs",
    "tracker_names",
    "eval_mot",
    "eval_otb",
    "LookBack",
    "lookback_param_defs",
    "read_frame",
]

#: Column order of the arrays ``update`` returns.
COLUMNS = ("x1", "y1", "x2", "y2", "id", "score", "class", "det_index")


def _array(a: Any, name: str, dtype: type, ndim: int) -> np.ndarray:
    """``a`` as a ``dtype`` array of ``ndim`` dimensions, without a copy when it already is one.

    The trackers' ``update`` (in Rust) takes float64 and float32 arrays as they are and calls this for
    any other argument (lists, integer arrays, ``[]`` for an empty frame): the one place where array-likes
    are converted and their dtype and dimensions checked."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{name}: expected a numeric array, found dtype {arr.dtype}")
    if arr.ndim != ndim:
        if arr.size == 0 and ndim == 2:
            # An empty frame given as [] or np.zeros(0).
            arr = arr.reshape(0, 4 if name == "xyxy" else 0)
        else:
            raise ValueError(f"{name}: expected {ndim} dimensions, found shape {arr.shape}")
    if dtype is np.int64 and arr.dtype.kind == "f":
        if not np.all(arr == np.round(arr)):
            raise ValueError(f"{name}: expected integer class indices, found {arr}")
    return arr.astype(dtype, copy=False)


class Tracker(_kestrel.Tracker):
    """A kestrel tracker by name (``Tracker("bytetrack", track_thresh=0.6)``); the classes below fix it."""

    def __new__(cls, name: str, **params: Any) -> "Tracker":
        return super().__new__(cls, name, params)

    def __init__(self, name: str, **params: Any) -> None:
        pass

    # ``update`` is the extension's own method (documented there): called straight from Python, no
    # Python frame in between. float64 and float32 arrays are read in place; anything else goes through
    # ``_array`` above, called back from Rust.

    def __reduce__(self):
        # The whole state as bytes (the library's tracker structs through serde, in CBOR); ``_restore``
        # rebuilds the same class around it without running ``__init__``.
        return (_restore, (type(self), self.name, self._get_state()))

    def __repr__(self) -> str:
        changed = {d[0]: v for d, (_, v) in zip(param_defs(self.name), self.params) if v != d[2]}
        args = ", ".join(f"{k}={v}" for k, v in changed.items())
        return f"{type(self).__name__}({args})"


def _restore(cls: type, name: str, state: bytes) -> "Tracker":
    """Unpickling: a ``cls`` tracker with the state ``Tracker.__reduce__`` saved."""
    obj = _kestrel.Tracker.__new__(cls, name, {})
    obj._set_state(state)
    return obj


def _fixed(tracker: str, cls_name: str, doc: str) -> type:
    def __new__(cls, **params: Any):
        return _kestrel.Tracker.__new__(cls, tracker, params)

    def __init__(self, **params: Any) -> None:
        pass

    lines = [f"{d[0]} ({d[1]}, default {d[2]}): {d[3]}" for d in param_defs(tracker)]
    full = doc + "\n\nParameters (keyword arguments):\n\n" + "\n".join("- " + l for l in lines)
    return type(cls_name, (Tracker,), {"__new__": __new__, "__init__": __init__, "__doc__": full, "__module__": __name__})


SORT = _fixed("sort", "SORT", "SORT (Bewley et al. 2016).")
ByteTrack = _fixed("bytetrack", "ByteTrack", "ByteTrack (Zhang et al. 2022).")
OCSORT = _fixed("ocsort", "OCSORT", "OC-SORT (Cao et al. 2023).")
CenterTrack = _fixed("centertrack", "CenterTrack", "CenterTrack's greedy centre association (Zhou et al. 2020).")
BoTSORT = _fixed(
    "botsort",
    "BoTSORT",
    "BoT-SORT (Aharon et al. 2022); appearance where update gets embeddings, camera motion where it gets warp.",
)
DeepSORT = _fixed("deepsort", "DeepSORT", "DeepSORT (Wojke et al. 2017); update needs embeddings.")
StrongSORT = _fixed("strongsort", "StrongSORT", "StrongSORT (Du et al. 2023); update needs embeddings.")
Best = _fixed(
    "best",
    "Best",
    "kestrel's best online tracker (docs/best.md): BoT-SORT's motion, camera motion and appearance, a "
    "height-modulated IoU, ByteTrack's low-score stage and OC-SORT's re-update.",
)


def eval_mot(
    gt_dir: "os.PathLike[str] | str",
    results_dir: "os.PathLike[str] | str",
    benchmark: str = "MOT17",
    sequences: Optional[Sequence[str]] = None,
    threads: int = 0,
) -> dict:
    """Scores a MOTChallenge split exactly as TrackEval does.

    ``gt_dir/<SEQ>/gt/gt.txt`` (with ``seqinfo.ini``) against ``results_dir/<SEQ>.txt``; ``sequences``
    None scores every sequence with a result file. Returns ``{"benchmark", "sequences": {SEQ: {...}},
    "COMBINED": {...}}`` with TrackEval's field names (HOTA, MOTA, IDF1, ...). Bad files raise ValueError
    naming the file and line.
    """
    seqs = None if sequences is None else [str(s) for s in sequences]
    text = _kestrel.eval_mot_json(os.fspath(gt_dir), os.fspath(results_dir), benchmark, seqs, threads)
    return json.loads(text)


def eval_otb(
    gt: "os.PathLike[str] | str",
    result: "os.PathLike[str] | str",
    ncd_threshold: float = 0.5,
) -> dict:
    """Scores a single-target result OTB-style, as ``kestrel eval otb`` does.

    ``gt`` is an OTB ``groundtruth_rect.txt`` (x, y, w, h per line); ``result`` either OTB lines (one box
    per frame) or MOTChallenge rows (several boxes in a frame are reduced to the one with the highest IoU
    with the ground truth; a frame without rows has no box). Returns the CLI's ``--json`` fields:
    ``frames``, ``iou_tp`` (IoU > 0.5), ``ncd_tp`` (NCD < ``ncd_threshold``), ``mean_iou``, ``success_auc``
    (IoU thresholds 0, 0.05, ..., 1), ``precision_20`` (centre error <= 20 px), all fractions, and
    ``ncd_threshold``. A result that does not cover the ground truth's frames as it stands (too few rows,
    rows past the end) gives a ``UserWarning`` saying so; bad files raise ValueError naming file and line.
    """
    text, note = _kestrel.eval_otb_json(os.fspath(gt), os.fspath(result), float(ncd_threshold))
    if note is not None:
        warnings.warn(f"{note} ({os.fspath(gt)})", stacklevel=2)
    return json.loads(text)


class LookBack(_kestrel.LookBack):
    """The look-back pipeline for a camera loop: tracks at every frame, the detector's stale answers
    marched to the present with optical flow (``kestrel lookback``; docs/lookback.md).

    ``mode``: ``lookback-plus`` (default), ``lookback`` (YOLBO as published), or a baseline
    (``motion-off``, ``roi-every-frame``, ``full-frame-flow``, ``every-frame``); ``frame_rate`` the
    camera's; ``max_lag`` the oldest answer, in frames behind the newest frame, that is marched exactly
    (the frames kept; an older one is still applied, with the motion that is left). Parameters by the
    library's names (``kestrel.lookback_param_defs()``): as keyword arguments, or ``params`` for the
    dotted ones (``params={"plus.points": 50}``). Bad names and values raise ValueError.

    A camera loop::

        lb = kestrel.LookBack(frame_rate=30)
        for frame in camera:                       # (H, W, 3) uint8 RGB
            k = lb.frames_read                     # this frame's index
            offer = detector_is_free()
            tracks = lb.update(frame, offered=offer)   # (M, 8), at once
            if offer:
                submit(k, frame)                   # the detector thread calls lb.detections(k, xyxy, scores)

    ``update`` releases the GIL while it works and ``detections`` only queues the answer, so a detector in
    another Python thread (onnxruntime, torch, ... release the GIL too) runs beside the loop.
    """

    def __new__(
        cls,
        mode: str = "lookback-plus",
        frame_rate: float = 30.0,
        max_lag: int = 10,
        params: Optional[dict] = None,
        **kwargs: Any,
    ) -> "LookBack":
        merged = dict(params or {})
        merged.update(kwargs)
        if isinstance(max_lag, bool) or not isinstance(max_lag, (int, np.integer)) or max_lag < 0:
            raise ValueError(f"max_lag: expected a non-negative integer, found {max_lag!r}")
        return super().__new__(cls, mode, float(frame_rate), int(max_lag), merged)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __reduce__(self):
        # The pipeline holds the camera's recent frames (pyramids) and flow state tied to a live stream;
        # unlike the trackers' state it is not serialised.
        raise TypeError("kestrel.LookBack cannot be pickled: it holds a live stream's frames; build one per process")

    def update(self, frame: Any, offered: bool = False) -> np.ndarray:
        """Frame ``frames_read`` (``(H, W, 3)`` uint8 RGB) in, its tracks out: ``(M, 8)`` float64 rows
        x1, y1, x2, y2, id, score, class, -1. The answers handed in since the last call are applied first;
        ``offered`` marks this frame as handed to the detector (its answer is expected later)."""
        arr = np.asarray(frame)
        if arr.dtype != np.uint8:
            raise ValueError(f"frame: expected dtype uint8, found {arr.dtype}")
        if arr.ndim != 3:
            raise ValueError(f"frame: expected shape (H, W, 3), found {arr.shape}")
        return super().update(arr, bool(offered))

    def detections(self, frame_index: int, xyxy: Any, scores: Any, classes: Optional[Any] = None) -> None:
        """The detector's answer for frame ``frame_index`` (already read): boxes ``(N, 4)`` x1, y1, x2, y2,
        ``scores`` ``(N,)``, ``classes`` ``(N,)`` or None. Safe from any thread; applied at the next
        ``update``."""
        if isinstance(frame_index, bool) or not isinstance(frame_index, (int, np.integer)) or frame_index < 0:
            raise ValueError(f"frame_index: expected a frame index >= 0, found {frame_index!r}")
        xyxy = _array(xyxy, "xyxy", np.float64, 2)
        scores = _array(scores, "scores", np.float64, 1)
        if classes is not None:
            classes = _array(classes, "classes", np.int64, 1)
        super().detections(int(frame_index), xyxy, scores, classes)

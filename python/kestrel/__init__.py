"""kestrel: multi-object tracking and TrackEval-exact evaluation, from Rust.

Trackers take one frame's detections as numpy arrays and return that frame's tracks::

    import numpy as np, kestrel
    tracker = kestrel.ByteTrack(track_thresh=0.6)
    rows = tracker.update(xyxy, scores)          # (M, 8): x1, y1, x2, y2, id, score, class, det_index

Parameters are the reference implementations' names; ``kestrel.param_defs("bytetrack")`` lists them with
their types, defaults and documentation. Bad values raise ``ValueError`` naming the parameter.
"""

from __future__ import annotations

import json
import os
from typing import Any, Optional, Sequence

import numpy as np

from . import _kestrel
from ._kestrel import param_defs, tracker_names

__all__ = [
    "Tracker",
    "SORT",
    "ByteTrack",
    "OCSORT",
    "CenterTrack",
    "DeepSORT",
    "StrongSORT",
    "param_defs",
    "tracker_names",
    "eval_mot",
]

#: Column order of the arrays ``update`` returns.
COLUMNS = ("x1", "y1", "x2", "y2", "id", "score", "class", "det_index")


def _array(a: Any, name: str, dtype: type, ndim: int) -> np.ndarray:
    """``a`` as a ``dtype`` array of ``ndim`` dimensions, without a copy when it already is one."""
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

    def update(
        self,
        xyxy: Any,
        scores: Any,
        classes: Optional[Any] = None,
        embeddings: Optional[Any] = None,
    ) -> np.ndarray:
        """One frame's detections in, that frame's tracks out.

        ``xyxy`` (N, 4) boxes x1, y1, x2, y2 in pixels; ``scores`` (N,); ``classes`` (N,) integer class
        indices or None; ``embeddings`` (N, D) appearance features (DeepSORT / StrongSORT) or None.
        Returns an (M, 8) float64 array: x1, y1, x2, y2, id, score, class (-1 without classes), and the
        index of the detection that updated the track in this frame (-1 when it coasted).
        """
        xyxy = _array(xyxy, "xyxy", np.float64, 2)
        scores = _array(scores, "scores", np.float64, 1)
        if classes is not None:
            classes = _array(classes, "classes", np.int64, 1)
        if embeddings is not None:
            embeddings = _array(embeddings, "embeddings", np.float32, 2)
        return super().update(xyxy, scores, classes, embeddings)

    def __repr__(self) -> str:
        changed = {d[0]: v for d, (_, v) in zip(param_defs(self.name), self.params) if v != d[2]}
        args = ", ".join(f"{k}={v}" for k, v in changed.items())
        return f"{type(self).__name__}({args})"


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
DeepSORT = _fixed("deepsort", "DeepSORT", "DeepSORT (Wojke et al. 2017); update needs embeddings.")
StrongSORT = _fixed("strongsort", "StrongSORT", "StrongSORT (Du et al. 2023); update needs embeddings.")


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

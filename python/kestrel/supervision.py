"""supervision's tracker interface on kestrel's ByteTrack: ``update_with_detections(sv.Detections)``.

A script written for supervision's ``sv.ByteTrack`` switches by changing the import::

    from kestrel.supervision import ByteTrack
    tracker = ByteTrack(track_activation_threshold=0.25, lost_track_buffer=30)
    detections = tracker.update_with_detections(detections)   # tracker_id filled

As supervision's tracker did, the result holds the input detections that belong to a track this frame
(boxes, class ids and data as given), in the tracker's output order, with ``tracker_id`` set. Requires the
``supervision`` package (``pip install kestrel[supervision]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import supervision as sv

from . import ByteTrack as _ByteTrack

# supervision's names with an exact kestrel equivalent.
_NAMES = {
    "track_activation_threshold": "track_thresh",
    "lost_track_buffer": "track_buffer",
    "minimum_matching_threshold": "match_thresh",
    "frame_rate": "frame_rate",
}


def kestrel_params(names: dict, params: dict) -> dict:
    """``params`` with the adapter's names mapped to kestrel's; kestrel's own names pass as they are."""
    return {names.get(k, k): v for k, v in params.items()}


def detections_to_arrays(detections: "sv.Detections"):
    """The (xyxy, scores, classes) arrays kestrel's ``update`` takes (scores 1 when absent).

    As they are: ``update`` reads float32 (what detectors give supervision) and float64 in place and
    converts any other dtype itself, so no copy is made here."""
    xyxy = np.asarray(detections.xyxy)
    scores = np.ones(len(xyxy)) if detections.confidence is None else np.asarray(detections.confidence)
    classes = None if detections.class_id is None else np.asarray(detections.class_id)
    return xyxy, scores, classes


class ByteTrack:
    """kestrel's ByteTrack with supervision's ``update_with_detections``.

    Parameters are ByteTrack's own (``track_thresh``, ``match_thresh``, ``track_buffer``, ...: see
    ``kestrel.ByteTrack``); supervision's ``track_activation_threshold``, ``lost_track_buffer``,
    ``minimum_matching_threshold`` and ``frame_rate`` (the same parameters under other names) are accepted.
    """

    def __init__(self, **params: Any) -> None:
        self.tracker = _ByteTrack(**kestrel_params(_NAMES, params))

    def update_with_detections(self, detections: "sv.Detections") -> "sv.Detections":
        """One frame: the detections that belong to a track, with ``tracker_id``."""
        rows = self.tracker.update(*detections_to_arrays(detections))
        idx = rows[:, 7].astype(np.int64)
        keep = idx >= 0
        out = detections[idx[keep]]
        out.tracker_id = rows[keep, 4].astype(int)
        return out

    def reset(self) -> None:
        """Forgets every track; identities restart at 1."""
        self.tracker.reset()

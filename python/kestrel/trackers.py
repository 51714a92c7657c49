"""roboflow ``trackers``' interface on kestrel's trackers: ``update(sv.Detections) -> sv.Detections``.

A script written for roboflow ``trackers`` switches by changing the import::

    from kestrel.trackers import ByteTrackTracker, SORTTracker, OCSORTTracker
    tracker = ByteTrackTracker(lost_track_buffer=30)
    detections = tracker.update(detections)

As roboflow's trackers do, every input detection comes back (in input order), with ``tracker_id`` the
track it updated or started this frame and -1 for those that belong to no reported track. The names
that mean exactly what an original parameter means are mapped (``lost_track_buffer``, ``frame_rate``,
``minimum_iou_threshold``); roboflow's others have no exact equivalent (its ByteTrack's activation and
split thresholds are one ``track_thresh`` in the original) and raise ValueError: pass kestrel's own names
(see ``kestrel.param_defs``). Requires the ``supervision`` package.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import supervision as sv

from . import OCSORT, SORT, ByteTrack
from .supervision import detections_to_arrays, kestrel_params


class _Adapter:
    _tracker: type = ByteTrack
    _names: dict = {}

    def __init__(self, **params: Any) -> None:
        self.tracker = self._tracker(**kestrel_params(self._names, params))

    def update(self, detections: "sv.Detections", frame: Optional[np.ndarray] = None) -> "sv.Detections":
        """One frame: the input detections with ``tracker_id`` (-1 for those in no reported track)."""
        rows = self.tracker.update(*detections_to_arrays(detections))
        ids = np.full(len(detections), -1, dtype=int)
        idx = rows[:, 7].astype(np.int64)
        keep = idx >= 0
        ids[idx[keep]] = rows[keep, 4].astype(int)
        out = detections[np.arange(len(detections))]
        out.tracker_id = ids
        return out

    def reset(self) -> None:
        """Forgets every track; identities restart at 1."""
        self.tracker.reset()


class ByteTrackTracker(_Adapter):
    """kestrel's ByteTrack behind roboflow's ``ByteTrackTracker`` interface."""

    _tracker = ByteTrack
    _names = {
        "lost_track_buffer": "track_buffer",
        "frame_rate": "frame_rate",
    }


class SORTTracker(_Adapter):
    """kestrel's SORT behind roboflow's ``SORTTracker`` interface."""

    _tracker = SORT
    _names = {"minimum_iou_threshold": "iou_threshold"}


class OCSORTTracker(_Adapter):
    """kestrel's OC-SORT behind roboflow's ``OCSORTTracker`` interface."""

    _tracker = OCSORT
    _names = {"minimum_iou_threshold": "iou_threshold"}

"""The supervision and roboflow-trackers adapters against kestrel's own trackers, with the real packages."""

import numpy as np
import pytest

import kestrel

sv = pytest.importorskip("supervision")
from kestrel.supervision import ByteTrack as SvByteTrack  # noqa: E402
from kestrel.trackers import ByteTrackTracker, SORTTracker  # noqa: E402
from conftest import data, frames_of, read_mot  # noqa: E402


def sequence():
    det = read_mot(data("MOT17/val_half/MOT17-09-FRCNN/det/det.txt"))
    return list(frames_of(det, int(det[:, 0].min()), int(det[:, 0].max())))


def test_supervision_adapter_gives_kestrels_ids():
    plain = kestrel.ByteTrack(track_thresh=0.6, match_thresh=0.9)
    adapter = SvByteTrack(track_activation_threshold=0.6, minimum_matching_threshold=0.9)
    n = 0
    for _f, xyxy, scores in sequence():
        classes = np.zeros(len(scores), dtype=int)
        rows = plain.update(xyxy, scores, classes)
        dets = sv.Detections(xyxy=xyxy.copy(), confidence=scores.copy(), class_id=classes)
        out = adapter.update_with_detections(dets)
        assert list(out.tracker_id) == [int(i) for i in rows[:, 4]]
        # The detections given back are the inputs that updated each track.
        np.testing.assert_array_equal(out.xyxy, xyxy[rows[:, 7].astype(int)])
        n += len(out)
    assert n > 2000


def test_roboflow_trackers_adapter_keeps_every_detection():
    plain = kestrel.SORT()
    adapter = SORTTracker(minimum_iou_threshold=0.3)
    n = 0
    for _f, xyxy, scores in sequence():
        rows = plain.update(xyxy, scores)
        out = adapter.update(sv.Detections(xyxy=xyxy.copy(), confidence=scores.copy()))
        assert len(out) == len(xyxy)
        np.testing.assert_array_equal(out.xyxy, xyxy)
        want = np.full(len(xyxy), -1)
        want[rows[:, 7].astype(int)] = rows[:, 4]
        np.testing.assert_array_equal(out.tracker_id, want)
        n += int((want >= 0).sum())
    assert n > 2000


def test_adapter_names_without_an_exact_equivalent_are_refused():
    with pytest.raises(ValueError, match="track_activation_threshold"):
        ByteTrackTracker(track_activation_threshold=0.7)
    ByteTrackTracker(lost_track_buffer=60, frame_rate=25.0, track_thresh=0.5)


def test_roboflow_trackers_and_the_adapter_keep_the_same_contract():
    # roboflow's own ByteTrackTracker and kestrel's behind its interface, on the same frames: both give
    # back sv.Detections holding every input box once, with integer tracker ids (-1 for no track).
    roboflow = pytest.importorskip("trackers")
    theirs, ours = roboflow.ByteTrackTracker(), ByteTrackTracker()
    for _f, xyxy, scores in sequence()[:100]:
        for tracker in (theirs, ours):
            out = tracker.update(sv.Detections(xyxy=xyxy.copy(), confidence=scores.copy()))
            assert isinstance(out, sv.Detections) and len(out) == len(xyxy)
            key = lambda a: sorted(map(tuple, np.round(a, 6)))
            assert key(out.xyxy) == key(xyxy)
            assert out.tracker_id.dtype.kind == "i" and out.tracker_id.min() >= -1

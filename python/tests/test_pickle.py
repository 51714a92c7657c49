"""Trackers pickle with their whole state: a tracker pickled mid-sequence and restored in another process
continues with exactly the output of an unbroken run."""

import multiprocessing
import pickle

import numpy as np
import pytest

import kestrel
from conftest import data, frames_of, read_mot

# Every tracker, with the settings of its reference test where it has one.
MOTION_TRACKERS = [
    ("SORT", {}),
    ("ByteTrack", {"track_thresh": 0.6, "match_thresh": 0.9, "track_buffer": 30, "min_box_area": 100}),
    ("OCSORT", {"use_byte": True}),
    ("CenterTrack", {"track_thresh": 0.5, "new_thresh": 0.6}),
    ("BoTSORT", {}),
    ("Best", {}),
]
APPEARANCE_TRACKERS = [("DeepSORT", {}), ("StrongSORT", {}), ("BoTSORT", {}), ("Best", {})]


def mot17_frames():
    det = read_mot(data("MOT17/val_half/MOT17-09-FRCNN/det/det.txt"))
    return [(xyxy, scores) for _f, xyxy, scores in frames_of(det, int(det[:, 0].min()), int(det[:, 0].max()))]


def vtest_frames():
    # YOLOX-Nano boxes with OSNet features (deep_sort's .npy layout: 10 MOT columns, then the feature).
    arr = np.load(data("reference/vtest_features/vtest100_yolox_osnet.npy"))
    frames = arr[:, 0].astype(int)
    out = []
    for f in range(1, frames.max() + 1):
        r = arr[frames == f]
        xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1)
        out.append((xyxy, r[:, 6], None, r[:, 10:].astype(np.float32)))
    return out


def run_frames(tracker, frames):
    return [tracker.update(*f) for f in frames]


def continue_elsewhere(job):
    """In a worker process: unpickle the tracker, run the remaining frames, return the outputs and the
    tracker's name and type (what the worker saw)."""
    state, frames = job
    tracker = pickle.loads(state)
    return run_frames(tracker, frames), tracker.name, type(tracker).__name__


def cases():
    mot, vt = mot17_frames(), vtest_frames()
    return [(name, params, mot) for name, params in MOTION_TRACKERS] + [
        (name, params, vt) for name, params in APPEARANCE_TRACKERS
    ]


def test_a_tracker_pickled_mid_sequence_continues_identically_in_another_process():
    jobs, unbroken, heads = [], [], []
    for name, params, frames in cases():
        cut = len(frames) // 2
        whole = run_frames(getattr(kestrel, name)(**params), frames)
        tracker = getattr(kestrel, name)(**params)
        head = run_frames(tracker, frames[:cut])
        # Mid-sequence there are live, lost and (for most) tentative tracks: the state is not trivial.
        assert sum(len(r) for r in head) > 100, name
        jobs.append((pickle.dumps(tracker), frames[cut:]))
        unbroken.append((whole, cut))
        heads.append(head)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        results = pool.map(continue_elsewhere, jobs)
    for (name, params, _), (whole, cut), head, (tail, got_name, got_type) in zip(cases(), unbroken, heads, results):
        assert got_type == name and got_name == getattr(kestrel, name)().name
        assert len(head) + len(tail) == len(whole)
        for k, (a, b) in enumerate(zip(head + tail, whole)):
            # Row for row, bit for bit.
            np.testing.assert_array_equal(a, b, err_msg=f"{name} frame {k} (cut at {cut})")
        # The tail is where the restored state matters: tracks born before the cut carry on.
        first_tail_ids = set(tail[0][:, 4]) if len(tail[0]) else set()
        assert first_tail_ids & set(np.concatenate([r[:, 4] for r in head])), name


def test_the_pickled_copy_is_independent_and_keeps_its_parameters():
    frames = mot17_frames()
    t = kestrel.ByteTrack(track_thresh=0.55, track_buffer=17)
    run_frames(t, frames[:50])
    copy = pickle.loads(pickle.dumps(t))
    assert type(copy) is kestrel.ByteTrack and copy.params == t.params
    assert dict(copy.params)["track_buffer"] == "17"
    # Both continue on their own: the same output, and running one does not move the other.
    a = run_frames(t, frames[50:80])
    b = run_frames(copy, frames[50:80])
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # A reset copy restarts identities at 1; the original goes on with its own (it has made many more).
    copy.reset()
    fresh = copy.update(*frames[80])
    assert fresh[:, 4].min() == 1
    assert t.update(*frames[80])[:, 4].max() > fresh[:, 4].max()


def test_a_state_that_is_not_a_tracker_state_raises_value_error():
    t = kestrel.SORT()
    with pytest.raises(ValueError, match="not a kestrel tracker state"):
        t._set_state(b"\x00\x01garbage")
    state = kestrel.SORT()._get_state()
    with pytest.raises(ValueError, match="not a kestrel tracker state"):
        t._set_state(state[: len(state) // 2])
    # Still usable after the failed restores.
    assert t.update(np.array([[0.0, 0.0, 10.0, 10.0]]), np.ones(1)).shape == (1, 8)

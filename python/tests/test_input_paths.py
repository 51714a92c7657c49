"""The trackers' ``update`` reads float64 and float32 arrays in place (any layout) and converts anything
else through ``kestrel._array``, as the package's Python wrapper used to convert every argument: each
form of the same detections gives the same tracks, on a dense real sequence (MOT17-04, 45 detections a
frame)."""

import numpy as np
import pytest

import kestrel
from conftest import data, frames_of, read_mot

SEQ = "MOT17-04-FRCNN"


@pytest.fixture(scope="module")
def frames():
    det = read_mot(data(f"MOT17/val_half/{SEQ}/det/det.txt"))
    # Classes made up from the row order (kestrel keeps a detection's class on its track): they must
    # come out in the class column, whichever integer dtype carried them.
    out = []
    for _, xyxy, scores in frames_of(det, int(det[:, 0].min()), int(det[:, 0].max())):
        out.append((xyxy, scores, np.arange(len(scores), dtype=np.int64) % 3))
    return out


def run(frames, form, tracker="ByteTrack", **params):
    """Every frame's rows, the detections given in ``form`` (a function of (xyxy, scores, classes))."""
    t = getattr(kestrel, tracker)(**params)
    return [t.update(*form(x, s, c)) for x, s, c in frames]


def same(a, b):
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b)):
        np.testing.assert_array_equal(x, y, err_msg=f"frame {k}")


def f64(x, s, c):
    return x, s, c


@pytest.mark.parametrize("tracker", ["ByteTrack", "SORT", "OCSORT"])
def test_float32_arrays_read_in_place_give_the_float64_results(frames, tracker):
    # The wrapper converted float32 to float64 (astype) before the tracker saw it; read in place and
    # widened value by value, the tracker sees the same numbers.
    f32 = lambda x, s, c: (x.astype(np.float32), s.astype(np.float32), c)
    widened = lambda x, s, c: (x.astype(np.float32).astype(np.float64), s.astype(np.float32).astype(np.float64), c)
    got, want = run(frames, f32, tracker), run(frames, widened, tracker)
    same(got, want)
    # float32 boxes with float64 scores (and the other way round) too.
    same(run(frames, lambda x, s, c: (x.astype(np.float32), s.astype(np.float32).astype(np.float64), c), tracker), want)
    same(run(frames, lambda x, s, c: (x.astype(np.float32).astype(np.float64), s.astype(np.float32), c), tracker), want)


def test_every_input_form_gives_the_same_tracks(frames):
    want = run(frames, f64, track_thresh=0.6, match_thresh=0.9)
    assert sum(len(r) for r in want) > 10_000 and want[-1].shape[1] == 8
    forms = {
        # Column-major and strided views: not one contiguous slice, read element by element.
        "fortran": lambda x, s, c: (np.asfortranarray(x), s, c),
        "strided": lambda x, s, c: (np.repeat(x, 2, axis=0)[::2], np.repeat(s, 2)[::2], c[::-1][::-1]),
        # Lists and other dtypes go through kestrel._array.
        "lists": lambda x, s, c: (x.tolist(), s.tolist(), c.tolist()),
        "int32 classes": lambda x, s, c: (x, s, c.astype(np.int32)),
        "float classes": lambda x, s, c: (x, s, c.astype(np.float64)),
    }
    for name, form in forms.items():
        got = run(frames, form, track_thresh=0.6, match_thresh=0.9)
        try:
            same(got, want)
        except AssertionError as e:
            raise AssertionError(f"{name}: {e}") from None
    # The class column holds the classes given.
    t = kestrel.ByteTrack()
    x, s, c = frames[0]
    rows = t.update(x, s, c)
    np.testing.assert_array_equal(rows[:, 6], c[rows[:, 7].astype(int)])


def test_each_call_returns_a_new_array(frames):
    # The rows of a frame stay as they were when later frames are tracked (no output buffer is reused
    # under the caller), and the caller may write to them.
    t = kestrel.ByteTrack()
    kept = [t.update(x, s) for x, s, _ in frames[:50]]
    copies = [r.copy() for r in kept]
    assert all(r.flags.c_contiguous and r.flags.writeable and r.flags.owndata for r in kept)
    for x, s, _ in frames[50:100]:
        t.update(x, s)
    same(kept, copies)
    kept[0][:] = -1
    same(kept[1:], copies[1:])


def test_an_empty_frame_in_any_form():
    t = kestrel.ByteTrack()
    for xyxy, scores in [([], []), (np.zeros((0, 4)), np.zeros(0)), (np.zeros((0, 4), np.float32), np.zeros(0, np.float32)), (np.zeros(0), np.zeros(0))]:
        rows = t.update(xyxy, scores)
        assert rows.shape == (0, 8) and rows.dtype == np.float64


def test_float32_bad_values_are_named():
    t = kestrel.ByteTrack()
    with pytest.raises(ValueError, match=r"xyxy\[1\]: expected finite"):
        t.update(np.array([[0, 0, 10, 10], [0, 0, np.nan, 10]], np.float32), np.ones(2, np.float32))
    with pytest.raises(ValueError, match=r"scores\[0\]: expected finite"):
        t.update(np.array([[0, 0, 10, 10]], np.float32), np.array([np.inf], np.float32))
    with pytest.raises(ValueError, match=r"xyxy\[0\]: expected x1 <= x2"):
        t.update(np.array([[10, 0, 0, 10]], np.float32), np.ones(1, np.float32))
    with pytest.raises(ValueError, match=r"xyxy: expected shape \(N, 4\), found \(1, 5\)"):
        t.update(np.zeros((1, 5), np.float32), np.ones(1, np.float32))
    with pytest.raises(ValueError, match="xyxy: expected 2 dimensions"):
        t.update(np.zeros((1, 4, 1), np.float32), np.ones(1, np.float32))

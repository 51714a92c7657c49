"""The trackers from Python: the original trackers' outputs row for row, parameters, bad input."""

import numpy as np
import pytest

import kestrel
from conftest import data, frames_of, read_mot

# ByteTrack's MOT17 ablation settings; track_buffer 14 / 25 for MOT17-05 / -13 (their frame rates).
BYTETRACK_SEQS = [
    ("MOT17-02-FRCNN", 30),
    ("MOT17-04-FRCNN", 30),
    ("MOT17-05-FRCNN", 14),
    ("MOT17-09-FRCNN", 30),
    ("MOT17-10-FRCNN", 30),
    ("MOT17-11-FRCNN", 30),
    ("MOT17-13-FRCNN", 25),
]


def run(tracker, det, first):
    """(frame, id) -> [l, t, w, h, score] over every frame from ``first`` to the last detection frame."""
    out = {}
    for f, xyxy, scores in frames_of(det, first, int(det[:, 0].max())):
        rows = tracker.update(xyxy, scores)
        for x1, y1, x2, y2, tid, score, _cls, _di in rows:
            assert (f, int(tid)) not in out
            out[(f, int(tid))] = np.array([x1, y1, x2 - x1, y2 - y1, score])
    return out


def test_bytetrack_reproduces_the_original_on_mot17_val_half():
    total = 0
    for seq, buffer in BYTETRACK_SEQS:
        det = read_mot(data(f"MOT17/val_half/{seq}/det/det.txt"))
        ref = read_mot(data(f"reference/trackers/MOT17-val_half/bytetrack_original/{seq}.txt"))
        tracker = kestrel.ByteTrack(track_thresh=0.6, match_thresh=0.9, track_buffer=buffer, min_box_area=100)
        mine = run(tracker, det, int(det[:, 0].min()))
        want = {(int(r[0]), int(r[1])): r[2:7] for r in ref}
        assert mine.keys() == want.keys(), seq
        for key, b in want.items():
            # The reference prints %.2f.
            np.testing.assert_allclose(np.round(mine[key], 2), b, atol=0.01 + 1e-9, rtol=0, err_msg=f"{seq} {key}")
        total += len(want)
    assert total == 45_830


def frame_rate(seq):
    """The sequence's ``frameRate`` from its seqinfo.ini."""
    for line in data(f"MOT17/val_half/{seq}/seqinfo.ini").read_text().splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "frameRate":
            return float(value)
    raise AssertionError(f"{seq}: no frameRate in seqinfo.ini")


def test_botsort_reproduces_the_original_on_mot17_val_half():
    # BoT-SORT without appearance and without camera motion (the reference's MOT17 settings are the
    # defaults), at each sequence's frame rate: botsort_original row for row, as the Rust test checks it.
    total = 0
    for seq, _ in BYTETRACK_SEQS:
        det = read_mot(data(f"MOT17/val_half/{seq}/det/det.txt"))
        ref = read_mot(data(f"reference/trackers/MOT17-val_half/botsort_original/{seq}.txt"))
        tracker = kestrel.BoTSORT(frame_rate=frame_rate(seq))
        mine = run(tracker, det, int(det[:, 0].min()))
        want = {(int(r[0]), int(r[1])): r[2:7] for r in ref}
        assert mine.keys() == want.keys(), seq
        for key, b in want.items():
            np.testing.assert_allclose(np.round(mine[key], 2), b, atol=0.01 + 1e-9, rtol=0, err_msg=f"{seq} {key}")
        total += len(want)
    assert total == 46_171


def read_gmc(path):
    """BoT-SORT's GMC file: per line, a frame index then the 2x3 warp row-major."""
    rows = np.loadtxt(path, ndmin=2)
    return [r[1:7].reshape(2, 3) for r in rows]


def test_botsort_with_camera_motion_from_gmc_files_reproduces_the_original():
    # The same with the staged GMC files' warps given to update, one line per update call
    # (botsort_gmcfile_original; `kestrel track --gmc-dir` in the CLI).
    total = 0
    for seq, _ in BYTETRACK_SEQS:
        det = read_mot(data(f"MOT17/val_half/{seq}/det/det.txt"))
        ref = read_mot(data(f"reference/trackers/MOT17-val_half/botsort_gmcfile_original/{seq}.txt"))
        warps = read_gmc(data(f"reference/botsort_gmc/MOT17_ablation/GMC-{seq[:8]}.txt"))
        tracker = kestrel.BoTSORT(frame_rate=frame_rate(seq))
        mine = {}
        for k, (f, xyxy, scores) in enumerate(frames_of(det, int(det[:, 0].min()), int(det[:, 0].max()))):
            for x1, y1, x2, y2, tid, score, _cls, _di in tracker.update(xyxy, scores, warp=warps[k]):
                mine[(f, int(tid))] = np.array([x1, y1, x2 - x1, y2 - y1, score])
        want = {(int(r[0]), int(r[1])): r[2:7] for r in ref}
        assert mine.keys() == want.keys(), seq
        for key, b in want.items():
            np.testing.assert_allclose(np.round(mine[key], 2), b, atol=0.01 + 1e-9, rtol=0, err_msg=f"{seq} {key}")
        total += len(want)
    assert total == 46_276


def test_bad_warp_raises_value_error():
    t = kestrel.BoTSORT()
    with pytest.raises(ValueError, match=r"warp: expected shape \(2, 3\) or \(3, 3\)"):
        t.update(np.array([box(0, 0)]), np.ones(1), warp=np.eye(2))
    with pytest.raises(ValueError, match="warp: expected finite"):
        t.update(np.array([box(0, 0)]), np.ones(1), warp=np.full((2, 3), np.nan))


SORT_SEQS = [
    "ADL-Rundle-6", "ADL-Rundle-8", "ETH-Bahnhof", "ETH-Pedcross2", "ETH-Sunnyday", "KITTI-13",
    "KITTI-17", "PETS09-S2L1", "TUD-Campus", "TUD-Stadtmitte", "Venice-2",
]


def test_sort_reproduces_the_original_on_mot15_train():
    total = 0
    for seq in SORT_SEQS:
        det = read_mot(data(f"MOT15/train/{seq}/det/sort_frcnn_det.txt"))
        ref = read_mot(data(f"reference/trackers/MOT15-train/sort_original/{seq}.txt"))
        mine = run(kestrel.SORT(), det, 1)
        # The original's id counter runs on across sequences: ids agree up to one consistent offset.
        offset = int(ref[:, 1].min()) - min(k[1] for k in mine)
        want = {(int(r[0]), int(r[1]) - offset): r[2:6] for r in ref}
        assert mine.keys() == want.keys(), seq
        for key, b in want.items():
            np.testing.assert_allclose(mine[key][:4], b, atol=0.01 + 1e-9, rtol=0, err_msg=f"{seq} {key}")
        total += len(want)
    assert total > 0


def iou(b, boxes):
    """IoU of box ``b`` with each of ``boxes`` (x1, y1, x2, y2, continuous coordinates)."""
    w = np.clip(np.minimum(b[2], boxes[:, 2]) - np.maximum(b[0], boxes[:, 0]), 0, None)
    h = np.clip(np.minimum(b[3], boxes[:, 3]) - np.maximum(b[1], boxes[:, 1]), 0, None)
    inter = w * h
    area = lambda x: (x[..., 2] - x[..., 0]) * (x[..., 3] - x[..., 1])
    return inter / (area(b) + area(boxes) - inter)


def box(x, y, w=40.0, h=100.0):
    return [x, y, x + w, y + h]


def test_output_columns_and_det_index():
    t = kestrel.ByteTrack()
    xyxy = np.array([box(100, 50), box(400, 50)])
    scores = np.array([0.9, 0.8])
    classes = np.array([2, 7])
    first = t.update(xyxy, scores, classes)
    assert first.shape == (2, 8) and first.dtype == np.float64
    # Frame 1 activates every track (ByteTrack's first frame).
    assert sorted(first[:, 4]) == [1.0, 2.0]
    # Reversed input order: each track's detection index follows its object.
    second = t.update(xyxy[::-1] + 3.0, scores[::-1], classes[::-1])
    by_id = {int(r[4]): r for r in second}
    assert by_id[1][7] == 1 and by_id[2][7] == 0
    assert by_id[1][6] == 2 and by_id[2][6] == 7
    np.testing.assert_allclose(by_id[1][5], 0.9)
    t.reset()
    again = t.update(xyxy, scores)
    assert sorted(again[:, 4]) == [1.0, 2.0] and set(again[:, 6]) == {-1.0}


def test_empty_frames():
    t = kestrel.SORT()
    assert t.update(np.zeros((0, 4)), np.zeros(0)).shape == (0, 8)
    assert t.update([], []).shape == (0, 8)


def test_parameters_by_their_original_names():
    t = kestrel.ByteTrack(track_thresh=0.6, track_buffer=14, mot20=True)
    p = dict(t.params)
    assert p["track_thresh"] == "0.6" and p["track_buffer"] == "14" and p["mot20"] == "true"
    names = [d[0] for d in kestrel.param_defs("bytetrack")]
    assert names[:3] == ["track_thresh", "track_buffer", "match_thresh"] or "match_thresh" in names
    assert set(kestrel.tracker_names()) == {
        "sort", "bytetrack", "ocsort", "centertrack", "botsort", "deepsort", "strongsort", "best"
    }
    assert "track_thresh" in kestrel.ByteTrack.__doc__


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"track_treshold": 0.5}, ["track_treshold", "track_thresh"]),
        ({"track_buffer": -1}, ["track_buffer"]),
        ({"track_buffer": 2.5}, ["track_buffer"]),
        ({"match_thresh": "high"}, ["match_thresh"]),
        ({"match_thresh": [1]}, ["match_thresh"]),
        ({"mot20": 0.5}, ["mot20"]),
    ],
)
def test_bad_parameters_raise_value_error_naming_them(kwargs, words):
    with pytest.raises(ValueError) as e:
        kestrel.ByteTrack(**kwargs)
    for w in words:
        assert w in str(e.value)


def test_out_of_range_parameter():
    with pytest.raises(ValueError, match="iou_threshold"):
        kestrel.SORT(iou_threshold=1.5)


@pytest.mark.parametrize(
    "xyxy, scores, classes, words",
    [
        (np.zeros((2, 3)), np.zeros(2), None, ["xyxy", "(N, 4)"]),
        (np.zeros(4), np.zeros(1), None, ["xyxy", "dimensions"]),
        (np.zeros((2, 4)), np.zeros(3), None, ["scores"]),
        (np.zeros((2, 4)), np.zeros((2, 1)), None, ["scores", "dimensions"]),
        (np.array([[0, 0, 1, np.nan]]), np.ones(1), None, ["xyxy[0]", "finite"]),
        (np.array([[0, 0, 1, np.inf]]), np.ones(1), None, ["xyxy[0]", "finite"]),
        (np.array([box(0, 0)]), np.array([np.nan]), None, ["scores[0]", "finite"]),
        (np.array([[10, 0, 5, 10]]), np.ones(1), None, ["xyxy[0]", "negative width"]),
        (np.array([["a", "b", "c", "d"]]), np.ones(1), None, ["xyxy", "dtype"]),
        (np.array([box(0, 0)]), np.ones(1), np.array([0.5]), ["classes"]),
        (np.array([box(0, 0)]), np.ones(1), np.array([1, 2]), ["classes"]),
    ],
)
def test_bad_input_raises_value_error(xyxy, scores, classes, words):
    t = kestrel.OCSORT()
    with pytest.raises(ValueError) as e:
        t.update(xyxy, scores, classes)
    for w in words:
        assert w in str(e.value)
    # The tracker is still usable.
    assert t.update(np.array([box(0, 0)]), np.ones(1)).shape[1] == 8


def test_appearance_trackers_need_embeddings():
    t = kestrel.DeepSORT()
    assert t.needs_embeddings
    with pytest.raises(ValueError, match="embeddings"):
        t.update(np.array([box(0, 0)]), np.ones(1))
    with pytest.raises(ValueError, match="embeddings"):
        t.update(np.array([box(0, 0)]), np.ones(1), embeddings=np.ones((2, 8)))


@pytest.mark.parametrize("tracker, reference", [("DeepSORT", "deepsort_original"), ("StrongSORT", "strongsort_original")])
def test_appearance_trackers_reproduce_the_originals_on_vtest(tracker, reference):
    # YOLOX-Nano boxes with OSNet features in deep_sort's .npy layout (10 MOT columns, then the feature);
    # the original drivers run frames 1..last with the trackers' default settings.
    arr = np.load(data("reference/vtest_features/vtest100_yolox_osnet.npy"))
    want = read_mot(data(f"reference/trackers/vtest/{reference}/vtest100.txt"))
    t = getattr(kestrel, tracker)()
    got, indexed = [], 0
    frames = arr[:, 0].astype(int)
    for f in range(1, frames.max() + 1):
        r = arr[frames == f]
        xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1)
        rows = t.update(xyxy, r[:, 6], embeddings=r[:, 10:].astype(np.float32))
        for x1, y1, x2, y2, tid, _score, _cls, di in rows:
            got.append([f, tid, x1, y1, x2 - x1, y2 - y1])
            if di >= 0:
                # The reported box is the Kalman update with detection `di` (pulled part way: appearance may match a
                # detection the prediction overlaps little): no other detection overlaps it more.
                ious = iou(np.array([x1, y1, x2, y2]), xyxy)
                assert ious[int(di)] == ious.max() > 0, (f, tid, di, ious)
                indexed += 1
    got = np.array(got)
    assert got.shape[0] == want.shape[0] > 100
    assert indexed > 0.8 * got.shape[0]
    np.testing.assert_array_equal(got[:, :2], want[:, :2])
    np.testing.assert_allclose(np.round(got[:, 2:], 2), want[:, 2:6], atol=0.0100001, rtol=0)


@pytest.mark.parametrize(
    "make", [lambda: kestrel.OCSORT(use_byte=True), lambda: kestrel.CenterTrack(track_thresh=0.5, new_thresh=0.6)]
)
def test_det_index_points_at_the_reported_detection(make):
    # OC-SORT and CenterTrack report the matched detection's box (OC-SORT through its observation's
    # conversions, CenterTrack in float32): with the index it must be that box, to a thousandth of a pixel.
    det = read_mot(data("MOT17/val_half/MOT17-09-FRCNN/det/det.txt"))
    t = make()
    checked = 0
    for _f, xyxy, scores in frames_of(det, int(det[:, 0].min()), int(det[:, 0].max())):
        rows = t.update(xyxy, scores)
        for r in rows[rows[:, 7] >= 0]:
            np.testing.assert_allclose(r[:4], xyxy[int(r[7])], atol=1e-3, rtol=0)
            checked += 1
    assert checked > 2000

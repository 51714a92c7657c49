"""kestrel.LookBack on OTB BlurCar2 (200 frames) with the staged YOLOX-Nano detections, fed as the virtual
clock feeds the library at skip 4 (frames 0, 5, 10, ... offered; each answer usable 5 frames later): the
IoU TP of `kestrel lookback`'s run on the same input (the CLI run in the same test where the binary is
built), lookback-plus not below lookback (as tests/lookback/blurcar2.rs asserts), and the same tracks when
the answers come from a detector thread."""

import json
import queue
import subprocess
import threading

import numpy as np
import pytest

import kestrel
from conftest import data
from test_otb import kestrel_cli

SKIP = 4
FRAMES = 200


@pytest.fixture(scope="module")
def clip():
    img = data("OTB/BlurCar2/img")
    frames = [kestrel.read_frame(p) for p in sorted(img.glob("*.jpg"))]
    assert len(frames) == FRAMES and frames[0].shape == (480, 640, 3) and frames[0].dtype == np.uint8
    det = np.loadtxt(data("reference/yolox_blurcar2/dets.txt"), delimiter=",", ndmin=2)
    answers = []
    for k in range(FRAMES):
        r = det[det[:, 0] == k + 1]
        answers.append((np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1), r[:, 6]))
    return frames, answers


def run_virtual(mode, frames, answers):
    """The virtual clock's schedule at SKIP, by hand: every frame's tracks."""
    lb = kestrel.LookBack(mode, frame_rate=30.0)
    out = []
    for k, frame in enumerate(frames):
        j = k - (SKIP + 1)
        if j >= 0 and j % (SKIP + 1) == 0:
            lb.detections(j, *answers[j])
        assert lb.frames_read == k
        out.append(lb.update(frame, offered=k % (SKIP + 1) == 0))
    return out


def write_rows(path, tracks):
    with open(path, "w") as f:
        for k, rows in enumerate(tracks):
            for x1, y1, x2, y2, tid, score, *_ in rows.tolist():
                # Full precision (repr): the evaluator sees the boxes the pipeline returned.
                f.write(f"{k + 1},{int(tid)},{x1!r},{y1!r},{x2 - x1!r},{y2 - y1!r},{score!r},-1,-1,-1\n")


def iou_tp(tmp_path, name, tracks):
    """IoU TP against the ground truth as `kestrel lookback` reads it (first 200 rows, 1-based to 0-based)."""
    gt = np.loadtxt(data("OTB/BlurCar2/groundtruth_rect.txt"), ndmin=2)[:FRAMES]
    gt[:, :2] -= 1.0
    gt_path = tmp_path / "gt.txt"
    np.savetxt(gt_path, gt, fmt="%.17g", delimiter=",")
    rows = tmp_path / f"{name}.txt"
    write_rows(rows, tracks)
    return kestrel.eval_otb(gt_path, rows)["iou_tp"]


def test_lookback_matches_the_cli_run_on_blurcar2(tmp_path, clip):
    frames, answers = clip
    got = {mode: iou_tp(tmp_path, mode, run_virtual(mode, frames, answers)) for mode in ("lookback", "lookback-plus")}
    print("IoU TP at skip 4:", got)
    assert got["lookback-plus"] >= got["lookback"] > 0.5
    cli = kestrel_cli()
    if cli is None:
        print("no kestrel binary built: the CLI comparison is left out")
        return
    out = tmp_path / "cli.json"
    subprocess.run(
        [
            cli, "lookback", "--frames", data("OTB/BlurCar2/img"), "--dets", data("reference/yolox_blurcar2/dets.txt"),
            "--gt", data("OTB/BlurCar2/groundtruth_rect.txt"), "--skips", str(SKIP), "--modes", "lookback,lookback-plus",
            "--clock", "virtual", "--json", out, "--quiet",
        ],
        check=True,
        capture_output=True,
    )
    runs = {r["mode"]: r for r in json.loads(out.read_text())["runs"] if r["skip"] == SKIP}
    for mode, v in got.items():
        assert v == runs[mode]["iou_tp"], (mode, v, runs[mode]["iou_tp"])


def test_answers_from_a_detector_thread_give_the_same_tracks(clip):
    # The detector runs in its own thread, taking the offered frames from a queue and handing its answer in
    # from there; an answer is applied at the first update after it came, so the thread hands it in when
    # the loop says that the frame where the virtual clock makes it usable is next (a detector of exactly
    # SKIP + 1 frames): the schedule, and so the tracks, are the single-thread run's.
    frames, answers = clip
    frames, want = frames[:60], run_virtual("lookback-plus", frames[:60], answers)
    lb = kestrel.LookBack("lookback-plus", frame_rate=30.0)
    jobs, due, done = queue.Queue(), {}, {}

    def detector():
        while (job := jobs.get()) is not None:
            k, _frame = job
            xyxy, scores = answers[k]  # the inference
            assert due[k].wait(30)
            lb.detections(k, xyxy, scores)
            done[k].set()

    thread = threading.Thread(target=detector)
    thread.start()
    got = []
    try:
        for k, frame in enumerate(frames):
            j = k - (SKIP + 1)
            if j >= 0 and j % (SKIP + 1) == 0:
                due[j].set()
                assert done[j].wait(30)
            offered = k % (SKIP + 1) == 0
            if offered:
                due[k], done[k] = threading.Event(), threading.Event()
                jobs.put((k, frame))
            got.append(lb.update(frame, offered=offered))
    finally:
        jobs.put(None)
        for e in due.values():
            e.set()
        thread.join()
    assert sum(len(r) for r in got) > 50
    for k, (a, b) in enumerate(zip(got, want)):
        np.testing.assert_array_equal(a, b, err_msg=f"frame {k}")


def test_lookback_bad_input():
    with pytest.raises(ValueError, match="mode"):
        kestrel.LookBack("lookforward")
    with pytest.raises(ValueError, match="interp-delayed"):
        kestrel.LookBack("interp-delayed")
    with pytest.raises(ValueError, match="keep_alive"):
        kestrel.LookBack(keep_alive=-1)
    with pytest.raises(ValueError, match="plus.points"):
        kestrel.LookBack(params={"plus.points": "many"})
    with pytest.raises(ValueError, match="frame_rate"):
        kestrel.LookBack(frame_rate=0)
    with pytest.raises(ValueError, match="max_lag"):
        kestrel.LookBack(max_lag=10**6)
    lb = kestrel.LookBack()
    with pytest.raises(ValueError, match="frame_index"):
        lb.detections(0, np.zeros((0, 4)), np.zeros(0))
    with pytest.raises(ValueError, match="uint8"):
        lb.update(np.zeros((48, 64, 3)))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        lb.update(np.zeros((48, 64), np.uint8))
    assert lb.update(np.zeros((48, 64, 3), np.uint8)).shape == (0, 8)
    with pytest.raises(ValueError, match="first frame's shape"):
        lb.update(np.zeros((40, 64, 3), np.uint8))
    with pytest.raises(ValueError, match=r"xyxy\[0\]"):
        lb.detections(0, np.array([[5.0, 5.0, 1.0, 1.0]]), np.ones(1))
    lb.detections(0, np.array([[5.0, 5.0, 20.0, 30.0]]), np.ones(1))
    assert lb.update(np.zeros((48, 64, 3), np.uint8)).shape == (1, 8)
    lb.reset()
    assert lb.frames_read == 0
    import pickle

    with pytest.raises(TypeError, match="cannot be pickled"):
        pickle.dumps(lb)
    with pytest.raises(ValueError, match="bad.jpg"):
        kestrel.read_frame("/nonexistent/bad.jpg")

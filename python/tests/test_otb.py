"""kestrel.eval_otb on OTB BlurCar2 with the staged YOLOX-Nano car detections: the reference README's
figures, an independent NumPy computation of every field, and the CLI's JSON where the binary is built."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import kestrel
from conftest import data


def cut_gt(tmp_path):
    """The first 200 ground-truth rows (the detections cover frames 1..200), made 0-based as the
    detections are (OTB is 1-based)."""
    gt = np.loadtxt(data("OTB/BlurCar2/groundtruth_rect.txt"), ndmin=2)[:200]
    gt[:, :2] -= 1.0
    path = tmp_path / "gt200.txt"
    np.savetxt(path, gt, fmt="%.6f", delimiter=",")
    return path, gt


def iou(a, b):
    """IoU of x, y, w, h boxes (continuous coordinates)."""
    w = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = w * h
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def numpy_otb(gt, det, ncd_threshold):
    """docs/eval.md's OTB section, written again: per frame the detection with the highest IoU (the nearest
    centre when none overlaps), then the fractions."""
    ious, errs, ncds = [], [], []
    for k, g in enumerate(gt):
        cands = det[det[:, 0] == k + 1][:, 2:6]
        if len(cands) == 0:
            ious.append(0.0), errs.append(np.inf), ncds.append(np.inf)
            continue
        o = [iou(g, c) for c in cands]
        gc = g[:2] + g[2:] / 2
        cc = cands[:, :2] + cands[:, 2:] / 2
        best = int(np.argmax(o)) if max(o) > 0 else int(np.argmin(np.hypot(*(cc - gc).T)))
        p = cands[best]
        ious.append(o[best])
        pc = p[:2] + p[2:] / 2
        errs.append(float(np.hypot(*(pc - gc))))
        ncds.append(float(np.hypot((pc[0] - gc[0]) / g[2], (pc[1] - gc[1]) / g[3])))
    ious, errs, ncds = map(np.array, (ious, errs, ncds))
    return {
        "frames": len(gt),
        "iou_tp": float(np.mean(ious > 0.5)),
        "ncd_tp": float(np.mean(ncds < ncd_threshold)),
        "mean_iou": float(np.mean(ious)),
        "success_auc": float(np.mean([np.mean(ious > t) for t in np.arange(21) * 0.05])),
        "precision_20": float(np.mean(errs <= 20.0)),
        "ncd_threshold": ncd_threshold,
    }


def kestrel_cli():
    """The `kestrel` binary of this checkout's cargo build, when there is one."""
    if os.environ.get("KESTREL_BIN"):
        return Path(os.environ["KESTREL_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", Path(__file__).resolve().parents[2] / "target"))
    for profile in ("debug", "release"):
        if (target / profile / "kestrel").is_file():
            return target / profile / "kestrel"
    return None


def test_eval_otb_on_blurcar2(tmp_path):
    gt_path, gt = cut_gt(tmp_path)
    dets = data("reference/yolox_blurcar2/dets.txt")
    got = kestrel.eval_otb(gt_path, dets, ncd_threshold=0.3)
    # reference/yolox_blurcar2/README.md: 199 of 200 frames with IoU > 0.5, mean best IoU 0.783.
    assert got["frames"] == 200 and got["iou_tp"] == 199 / 200
    assert round(got["mean_iou"], 3) == 0.783
    want = numpy_otb(gt, np.loadtxt(dets, delimiter=",", ndmin=2), 0.3)
    assert got.keys() == want.keys()
    for k, v in want.items():
        assert got[k] == pytest.approx(v, abs=1e-12, rel=0), k
    cli = kestrel_cli()
    if cli is None:
        print("no kestrel binary built: the CLI comparison is left out")
        return
    out = tmp_path / "cli.json"
    subprocess.run(
        [cli, "eval", "otb", "--gt", gt_path, "--result", dets, "--ncd-threshold", "0.3", "--json", out],
        check=True,
        capture_output=True,
    )
    assert json.loads(out.read_text()) == got


def test_eval_otb_notes_and_errors(tmp_path):
    # The whole ground truth against detections of the first 200 frames: the rest count as misses.
    n = len(np.loadtxt(data("OTB/BlurCar2/groundtruth_rect.txt"), ndmin=2))
    got = kestrel.eval_otb(data("OTB/BlurCar2/groundtruth_rect.txt"), data("reference/yolox_blurcar2/dets.txt"))
    assert n > 500 and got["frames"] == n and got["iou_tp"] <= 200 / n
    # Detection rows past the ground truth's frames are not scored, and the reader says so.
    _, gt = cut_gt(tmp_path)
    short = tmp_path / "gt100.txt"
    np.savetxt(short, gt[:100], fmt="%.6f", delimiter=",")
    with pytest.warns(UserWarning, match="past the 100 frames"):
        got = kestrel.eval_otb(short, data("reference/yolox_blurcar2/dets.txt"))
    assert got["frames"] == 100
    with pytest.raises(ValueError, match="ncd_threshold"):
        kestrel.eval_otb(data("OTB/BlurCar2/groundtruth_rect.txt"), data("reference/yolox_blurcar2/dets.txt"), -1)
    bad = tmp_path / "bad.txt"
    bad.write_text("1,2,3\nfoo\n")
    with pytest.raises(ValueError, match="bad.txt"):
        kestrel.eval_otb(data("OTB/BlurCar2/groundtruth_rect.txt"), bad)
    with pytest.raises(ValueError, match="missing.txt"):
        kestrel.eval_otb(tmp_path / "missing.txt", bad)

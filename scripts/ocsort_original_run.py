#!/usr/bin/env python3
"""Runs the original OC-SORT tracker on MOT17 val-half detections, as reference/README.md's `ocsort_original`
section describes, and writes one MOTChallenge result file per sequence.

The tracker itself is imported from an extracted, unmodified checkout of noahcao/OC_SORT
(commit 8462e7e729a93ccd3bd995c0a79a890336cb3a0b: `trackers/ocsort_tracker/{ocsort,association,kalmanfilter}.py`);
this file only drives it, like OC-SORT's MOT17 ablation evaluator (`yolox/evaluators/mot_evaluator.py`,
`evaluate_ocsort`, `utils/args.py` defaults):

- per sequence `KalmanBoxTracker.count = 0` and a new `OCSort(det_thresh=0.6, iou_threshold=0.3,
  asso_func="iou", delta_t=3, inertia=0.2, use_byte=...)` (max_age 30, min_hits 3);
- every frame from the first to the last frame of `<data>/<split>/<seq>/det/det.txt` (a frame without
  rows gets `np.empty((0, 5))`): dets `[x1, y1, x1 + w, y1 + h, score]` in file row order,
  `update(dets, (1, 1), (1, 1))`;
- each returned `[x1, y1, x2, y2, id]` with `w * h > 100` and not `w / h > 1.6` written, in the order returned,
  as `frame,id,x,y,w,h,1,-1,-1,-1` (`%.2f` boxes).

Needs numpy, scipy, lap (0.5.13) and filterpy (1.4.5; OC-SORT's own kalmanfilter.py imports
`filterpy.stats` and `filterpy.common`).

Usage:
    python scripts/ocsort_original_run.py OC_SORT_DIR DATA_DIR OUT_DIR [--split DIR] [--use-byte]
        [--seq NAME ...] [--report-branches]

OC_SORT_DIR is the extracted checkout (the folder holding `trackers/ocsort_tracker/`), DATA_DIR the data
root, `--split` the folder of sequences under it (`<seq>/det/det.txt`; default `MOT17/val_half`), OUT_DIR
where the `<seq>.txt` files go. `--report-branches` counts, per sequence, the BYTE and OCR rounds and whether
their `iou_left.max() > iou_threshold` held (by wrapping the `iou_batch` the tracker looks up; its code is
not changed).

Extracting the checkout (outside the repository), from a clone of noahcao/OC_SORT:
    git archive 8462e7e729a93ccd3bd995c0a79a890336cb3a0b trackers/ocsort_tracker | tar -x -C ../ext/OC_SORT
"""

import argparse
import os
import sys

import numpy as np


def read_dets(path):
    """Rows of a MOTChallenge detection file by frame: {frame: [[x1, y1, x2, y2, score], ...]}."""
    by_frame = {}
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            cols = line.split(",")
            if len(cols) < 7:
                sys.exit(f"{path}:{n}: expected at least 7 comma-separated columns, found {len(cols)}")
            frame = int(cols[0])
            x, y, w, h, score = (float(c) for c in cols[2:7])
            by_frame.setdefault(frame, []).append([x, y, x + w, y + h, score])
    return by_frame


DET_THRESH = 0.6
IOU_THRESHOLD = 0.3


def counting_iou(iou, counts):
    """`iou` (the original's `iou_batch`) counting, by round, the calls whose maximum exceeds the threshold:
    the BYTE round passes the low-score detections (all below det_thresh), OCR the high-score ones. The
    original calls its `asso_func` exactly once per round it enters, just before `if iou_left.max() > thr`."""

    def wrapped(dets, trks):
        out = iou(dets, trks)
        round_name = "byte" if (dets[:, 4] < DET_THRESH).all() else "ocr"
        fired = "fired" if np.array(out).max() > IOU_THRESHOLD else "not fired"
        key = f"{round_name} {fired}"
        counts[key] = counts.get(key, 0) + 1
        return out

    return wrapped


def run_sequence(ocsort_module, det_path, use_byte, counts=None):
    by_frame = read_dets(det_path)
    if not by_frame:
        return []
    ocsort_module.KalmanBoxTracker.count = 0
    if counts is not None:
        # OCSort.__init__ looks its asso_func up here; the tracker's code is left as it is.
        ocsort_module.ASSO_FUNCS["iou"] = counting_iou(ocsort_module.iou_batch, counts)
    tracker = ocsort_module.OCSort(
        det_thresh=DET_THRESH,
        iou_threshold=IOU_THRESHOLD,
        asso_func="iou",
        delta_t=3,
        inertia=0.2,
        use_byte=use_byte,
    )
    rows = []
    for frame in range(min(by_frame), max(by_frame) + 1):
        dets = np.array(by_frame.get(frame, []), dtype=np.float64).reshape(-1, 5)
        for t in tracker.update(dets, (1, 1), (1, 1)):
            w, h = t[2] - t[0], t[3] - t[1]
            vertical = w / h > 1.6
            if w * h > 100 and not vertical:
                rows.append("%d,%d,%.2f,%.2f,%.2f,%.2f,1,-1,-1,-1\n" % (frame, t[4], t[0], t[1], w, h))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("oc_sort_dir", help="extracted noahcao/OC_SORT checkout (holds trackers/ocsort_tracker/)")
    ap.add_argument("data_dir", help="data root (holds MOT17/val_half/)")
    ap.add_argument("out_dir", help="folder for the <seq>.txt result files")
    ap.add_argument("--split", default="MOT17/val_half", help="split folder under DATA_DIR (default MOT17/val_half)")
    ap.add_argument("--use-byte", action="store_true", help="OCSort(use_byte=True)")
    ap.add_argument("--seq", action="append", help="only these sequences (repeatable; default: all)")
    ap.add_argument(
        "--report-branches",
        action="store_true",
        help="also print, per sequence, how often the BYTE and OCR rounds ran and whether their "
        "`iou_left.max() > iou_threshold` held",
    )
    args = ap.parse_args()

    if not os.path.isdir(os.path.join(args.oc_sort_dir, "trackers", "ocsort_tracker")):
        sys.exit(f"{args.oc_sort_dir}: no trackers/ocsort_tracker/ folder (expected an extracted OC_SORT checkout)")
    sys.path.insert(0, os.path.abspath(args.oc_sort_dir))
    from trackers.ocsort_tracker import ocsort as ocsort_module

    split = os.path.join(args.data_dir, args.split)
    seqs = args.seq or sorted(s for s in os.listdir(split) if os.path.isdir(os.path.join(split, s)))
    os.makedirs(args.out_dir, exist_ok=True)
    for seq in seqs:
        det_path = os.path.join(split, seq, "det", "det.txt")
        counts = {} if args.report_branches else None
        rows = run_sequence(ocsort_module, det_path, args.use_byte, counts)
        out = os.path.join(args.out_dir, f"{seq}.txt")
        tmp = out + ".tmp"
        with open(tmp, "w") as f:
            f.writelines(rows)
        os.replace(tmp, out)
        print(f"{seq}: {len(rows)} rows -> {out}")
        if counts is not None:
            print("  " + ", ".join(f"{k}: {counts[k]}" for k in sorted(counts)))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Runs TrackEval (PyPI `trackeval` 1.3.0) on a ground-truth folder and a results folder and writes its full
results as JSON, in the layout of `shared/data/reference/trackeval/*.json` (and of `kestrel eval --json`).

kestrel's tests call this through `$KESTREL_PYTHON` to compare every value with kestrel's own evaluation, and
`kestrel bench eval --trackeval` calls it to time TrackEval on the same machine.

MOTChallenge:
    trackeval_run.py mot --benchmark MOT17 --gt MOT17/train --results DIR [--seqs A,B] [--json OUT]
        --gt is a split folder (<SEQ>/gt/gt.txt, <SEQ>/seqinfo.ini); --results holds <SEQ>.txt.
        The sequences are the .txt files of --results unless --seqs is given. A MOT17 -DPM/-SDP sequence whose
        folder is missing from --gt uses the -FRCNN folder (MOT17's gt is the same for the three detectors).
KITTI 2D box:
    trackeval_run.py kitti --gt KITTI/tracking/training --results DIR --seqmap FILE [--classes car,pedestrian]
        --gt holds label_02/<SEQ>.txt; --seqmap is a KITTI seqmap ("<seq> empty <first> <last+1>").

Prints `elapsed_s=<seconds>` (wall time of TrackEval's evaluate() alone, files included) and `cpu_s=<seconds>`
(its CPU time) on stdout.
"""

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time

CPU_S = float("nan")  # CPU seconds of evaluate(), robust to other load on the machine


def clean(v):
    """numpy values -> plain JSON values (NaN -> null), keeping ints as ints."""
    import numpy as np

    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return [clean(x) for x in v.tolist()]
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return None if math.isnan(f) else f
    return v


def link_mot_gt(gt, seqs, tmp):
    """A temporary split folder with one entry per sequence (symlinks), so -DPM/-SDP names can use -FRCNN gt."""
    for seq in seqs:
        src = os.path.join(gt, seq)
        if not os.path.isdir(src):
            for det in ("-DPM", "-SDP"):
                if seq.endswith(det):
                    alt = os.path.join(gt, seq[: -len(det)] + "-FRCNN")
                    if os.path.isdir(alt):
                        src = alt
        if not os.path.isdir(src):
            sys.exit("no ground-truth folder for sequence %s under %s" % (seq, gt))
        dst = os.path.join(tmp, seq)
        os.makedirs(os.path.join(dst, "gt"))
        os.symlink(os.path.abspath(os.path.join(src, "gt", "gt.txt")), os.path.join(dst, "gt", "gt.txt"))
        os.symlink(os.path.abspath(os.path.join(src, "seqinfo.ini")), os.path.join(dst, "seqinfo.ini"))


def run_mot(args, trackeval):
    seqs = args.seqs.split(",") if args.seqs else sorted(
        f[:-4] for f in os.listdir(args.results) if f.endswith(".txt"))
    tmp = tempfile.mkdtemp(prefix="trackeval_run_")
    try:
        gt_dir = os.path.join(tmp, "gt")
        trk_dir = os.path.join(tmp, "trackers")
        os.makedirs(gt_dir)
        os.makedirs(trk_dir)
        link_mot_gt(args.gt, seqs, gt_dir)
        os.symlink(os.path.abspath(args.results), os.path.join(trk_dir, "tracker"))
        dataset_config = {
            "GT_FOLDER": gt_dir,
            "TRACKERS_FOLDER": trk_dir,
            "TRACKERS_TO_EVAL": ["tracker"],
            "TRACKER_SUB_FOLDER": "",
            "SKIP_SPLIT_FOL": True,
            "BENCHMARK": args.benchmark,
            "SPLIT_TO_EVAL": "train",
            "SEQ_INFO": {s: None for s in seqs},
            "DO_PREPROC": True,
            "PRINT_CONFIG": False,
        }
        dataset = trackeval.datasets.MotChallenge2DBox(dataset_config)
        res, elapsed = evaluate(trackeval, dataset, args.metrics)
        out = res["MotChallenge2DBox"]["tracker"]
        return to_json(out, "pedestrian", seqs), elapsed
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run_kitti(args, trackeval):
    classes = args.classes.split(",")
    tmp = tempfile.mkdtemp(prefix="trackeval_run_")
    try:
        gt_dir = os.path.join(tmp, "gt")
        trk_dir = os.path.join(tmp, "trackers")
        os.makedirs(gt_dir)
        os.makedirs(trk_dir)
        os.symlink(os.path.abspath(os.path.join(args.gt, "label_02")), os.path.join(gt_dir, "label_02"))
        shutil.copy(args.seqmap, os.path.join(gt_dir, "evaluate_tracking.seqmap.val"))
        os.symlink(os.path.abspath(args.results), os.path.join(trk_dir, "tracker"))
        dataset_config = {
            "GT_FOLDER": gt_dir,
            "TRACKERS_FOLDER": trk_dir,
            "TRACKERS_TO_EVAL": ["tracker"],
            "TRACKER_SUB_FOLDER": "",
            "SPLIT_TO_EVAL": "val",
            "CLASSES_TO_EVAL": classes,
            "PRINT_CONFIG": False,
        }
        dataset = trackeval.datasets.Kitti2DBox(dataset_config)
        res, elapsed = evaluate(trackeval, dataset, args.metrics)
        out = res["Kitti2DBox"]["tracker"]
        seqs = [s for s in out if s != "COMBINED_SEQ"]
        return {"classes": {c: to_json(out, c, seqs) for c in classes}}, elapsed
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def evaluate(trackeval, dataset, metrics):
    eval_config = {
        "USE_PARALLEL": False,
        "PRINT_RESULTS": False,
        "PRINT_CONFIG": False,
        "TIME_PROGRESS": False,
        "OUTPUT_SUMMARY": False,
        "OUTPUT_DETAILED": False,
        "PLOT_CURVES": False,
        "LOG_ON_ERROR": None,
    }
    metric_objs = []
    for m in metrics.split(","):
        m = m.strip().lower()
        if m == "hota":
            metric_objs.append(trackeval.metrics.HOTA())
        elif m == "clear":
            metric_objs.append(trackeval.metrics.CLEAR({"THRESHOLD": 0.5, "PRINT_CONFIG": False}))
        elif m == "identity":
            metric_objs.append(trackeval.metrics.Identity({"THRESHOLD": 0.5, "PRINT_CONFIG": False}))
        elif m == "count":
            pass  # the Evaluator always adds Count
        else:
            sys.exit("unknown metric " + m)
    evaluator = trackeval.Evaluator(eval_config)
    t0 = time.perf_counter()
    c0 = time.process_time()
    res, _msg = evaluator.evaluate([dataset], metric_objs)
    elapsed = time.perf_counter() - t0
    global CPU_S
    CPU_S = time.process_time() - c0
    return res, elapsed


def to_json(out, cls, seqs):
    seq_res = {s: clean(out[s][cls]) for s in seqs}
    return {"sequences": seq_res, "COMBINED": clean(out["COMBINED_SEQ"][cls])}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mode", choices=["mot", "kitti"])
    p.add_argument("--benchmark", default="MOT17", help="MOT15, MOT16, MOT17 or MOT20 (mot mode)")
    p.add_argument("--gt", required=True, help="ground-truth folder")
    p.add_argument("--results", required=True, help="folder of <SEQ>.txt tracker results")
    p.add_argument("--seqs", default=None, help="comma-separated sequences (mot mode; default: all results)")
    p.add_argument("--seqmap", default=None, help="KITTI seqmap file (kitti mode)")
    p.add_argument("--classes", default="car,pedestrian", help="KITTI classes (kitti mode)")
    p.add_argument("--metrics", default="hota,clear,identity", help="comma-separated: hota,clear,identity")
    p.add_argument("--json", default=None, help="write the full results here")
    args = p.parse_args()

    import numpy as np
    import trackeval

    if args.mode == "mot":
        out, elapsed = run_mot(args, trackeval)
    else:
        if not args.seqmap:
            sys.exit("kitti mode needs --seqmap")
        out, elapsed = run_kitti(args, trackeval)
    out["trackeval_version"] = getattr(trackeval, "__version__", "1.3.0")
    out["numpy_version"] = np.__version__
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f)
    print("elapsed_s=%.6f" % elapsed)
    print("cpu_s=%.6f" % CPU_S)


if __name__ == "__main__":
    main()

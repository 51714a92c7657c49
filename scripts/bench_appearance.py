#!/usr/bin/env python3
"""Association speed of DeepSORT and BoT-SORT with the embeddings given: kestrel vs trackforge (vs the
original deep_sort for DeepSORT).

One core (the script pins itself and its children with taskset when available), the same .npy fed to all
three, time inside the trackers' per-frame calls only (no file reading, no writing):

* kestrel: `kestrel track --tracker deepsort --dets F.npy --timing-json` (its association time);
* trackforge's `DEEPSORT` (PyPI `trackforge`, Rust behind Python; `update(detections, embeddings)` per
  frame with the same min_confidence filter applied before, as deep_sort_app does; max_age 30 like the
  others);
* the original nwojke/deep_sort (`--deep-sort DIR`: a checkout kept outside this repository, never
  committed): its `deep_sort_app.create_detections` for every frame first (reading, untimed), then per
  frame the confidence filter, NMS, `tracker.predict()`, `tracker.update()` timed, with the README MOT16
  settings kestrel's defaults are. kestrel's time likewise covers its detection step, predict and update.

BoT-SORT (`--tracker botsort`): kestrel's `--tracker botsort --dets F.npy` (no camera motion, appearance on)
against trackforge's `BOTSORT` with the same thresholds (track_high_thresh 0.6 = its track_thresh,
new_track_thresh 0.7 = its det_thresh, match 0.8, buffer 30, proximity 0.5, appearance 0.25), fed every
detection of the frame with its feature (both trackers split the bands themselves). No original BoT-SORT
here: its Python needs torch and FastReID even with the encoder stubbed.

Inputs: vtest795 (`reference/vtest_features/vtest795_yolox_osnet.npy`, real OSNet features) and a MOT17
val-half sequence whose det.txt gets seeded random unit features (`--seed`, `--dim`), written once to a
temporary .npy that all three read.

What trackforge's DEEPSORT computes (trackforge 0.4.0; its Rust source, src/trackers/deepsort/): the same
settings as kestrel's (nn_budget 100, max_cosine_distance 0.2, max_iou_distance 0.7, n_init 3, max_age 30,
given here), features kept in f32, the gate applied after the appearance cost, but greedy matching instead
of the Hungarian one, and its tracker never calls the metric's `partial_fit`: the galleries stay empty, every
appearance cost is f32::MAX, nothing is matched by appearance and no feature is ever compared. Its tracks are
the same boxes whether it is given the OSNet features, random ones or constant ones (checked on vtest795).
So its DEEPSORT does by construction none of the gallery search that is most of kestrel's (and the
original's) work, whatever the settings: the k/tf column compares kestrel's full DeepSORT with a Kalman and
IoU tracker. For a comparison at equal work the script also runs every input with a constant 1-wide
feature (rows marked "1-d const"; `--no-equal-work` skips them): then kestrel's gallery search is as cheap
as it can be (kestrel then matches by appearance wherever the gate allows, so its tracks differ) and
trackforge converts 1 instead of 512 floats per detection (part of its timed `update`).

    python scripts/bench_appearance.py --kestrel target/release/kestrel --deep-sort /path/to/deep_sort \\
        [--tracker deepsort|botsort|both] [--data ../shared/data] [--seq MOT17-04-FRCNN] [--seed 0] \\
        [--dim 512] [--repeat 3] [--baseline OTHER_KESTREL]

Prints frames/s side by side and the ratios kestrel / trackforge and kestrel / original (and, with
--baseline, the other kestrel's frames/s, run alternately with the first, and kestrel / baseline). Wall-clock
figures: on a machine shared with other work they are provisional.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np


def pin_one_core():
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


def mot17_npy(data, seq, seed, dim, out):
    det = np.loadtxt(os.path.join(data, "MOT17/val_half", seq, "det/det.txt"), delimiter=",")
    det = det[:, :10] if det.shape[1] >= 10 else np.c_[det, -np.ones((len(det), 10 - det.shape[1]))]
    rng = np.random.default_rng(seed)
    feat = rng.standard_normal((len(det), dim)).astype(np.float32)
    feat /= np.linalg.norm(feat, axis=1, keepdims=True)
    np.save(out, np.c_[det, feat].astype(np.float32), allow_pickle=False)
    return out


def frames_of(arr):
    frames = arr[:, 0].astype(int)
    return int(frames.min()), int(frames.max())


def run_kestrel(binary, npy, tmp, tracker="deepsort"):
    out = os.path.join(tmp, "k.txt")
    timing = os.path.join(tmp, "k.json")
    cmd = [binary, "track", "--tracker", tracker, "--dets", npy, "--out", out, "--timing-json", timing]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", str(sorted(os.sched_getaffinity(0))[0])] + cmd
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t = json.load(open(timing))
    return t["frames"], t["assoc_seconds"]


def run_trackforge(arr, min_confidence=0.3):
    import trackforge

    tracker = trackforge.DEEPSORT(max_age=30, n_init=3, max_iou_distance=0.7, max_cosine_distance=0.2,
                                  nn_budget=100)
    first, last = frames_of(arr)
    by_frame = {}
    for row in arr:
        by_frame.setdefault(int(row[0]), []).append(row)
    prepared = []
    for f in range(first, last + 1):
        rows = [r for r in by_frame.get(f, []) if r[6] >= min_confidence]
        dets = [([float(v) for v in r[2:6]], float(r[6]), 0) for r in rows]
        embs = [[float(v) for v in r[10:]] for r in rows]
        prepared.append((dets, embs))
    t0 = time.perf_counter()
    for dets, embs in prepared:
        tracker.update(dets, embs)
    return len(prepared), time.perf_counter() - t0


def run_trackforge_botsort(arr):
    import trackforge

    tracker = trackforge.BOTSORT(track_thresh=0.6, track_buffer=30, match_thresh=0.8, det_thresh=0.7,
                                 second_match_thresh=0.5, proximity_thresh=0.5, appearance_thresh=0.25)
    first, last = frames_of(arr)
    by_frame = {}
    for row in arr:
        by_frame.setdefault(int(row[0]), []).append(row)
    prepared = []
    for f in range(first, last + 1):
        rows = by_frame.get(f, [])
        dets = [([float(v) for v in r[2:6]], float(r[6]), 0) for r in rows]
        embs = [[float(v) for v in r[10:]] for r in rows]
        prepared.append((dets, embs))
    t0 = time.perf_counter()
    for dets, embs in prepared:
        tracker.update(dets, embs)
    return len(prepared), time.perf_counter() - t0


def run_original(deep_sort_dir, npy, min_confidence=0.3, nms_max_overlap=1.0, nn_budget=100,
                 max_cosine_distance=0.2):
    sys.path.insert(0, deep_sort_dir)
    if not hasattr(np, "float"):
        np.float = float  # removed from NumPy 1.24; the original uses it
    if not hasattr(np, "int"):
        np.int = int
    from application_util import preprocessing
    from deep_sort import nn_matching
    from deep_sort.tracker import Tracker
    from deep_sort_app import create_detections

    mat = np.load(npy)
    first, last = frames_of(mat)
    metric = nn_matching.NearestNeighborDistanceMetric("cosine", max_cosine_distance, nn_budget)
    tracker = Tracker(metric)
    # create_detections scans the whole matrix for each frame: reading, not association, so outside the
    # timer (kestrel's figure excludes reading the file too).
    per_frame = [create_detections(mat, f, 0) for f in range(first, last + 1)]
    elapsed = 0.0
    for dets in per_frame:
        t0 = time.perf_counter()
        dets = [d for d in dets if d.confidence >= min_confidence]
        boxes = np.array([d.tlwh for d in dets])
        scores = np.array([d.confidence for d in dets])
        keep = preprocessing.non_max_suppression(boxes, nms_max_overlap, scores)
        dets = [dets[i] for i in keep]
        tracker.predict()
        tracker.update(dets)
        elapsed += time.perf_counter() - t0
    return last - first + 1, elapsed


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kestrel", required=True, help="the kestrel binary (a release build)")
    ap.add_argument("--deep-sort", help="a checkout of nwojke/deep_sort (outside the repo); needed for "
                    "deepsort unless --skip-original")
    ap.add_argument("--tracker", choices=["deepsort", "botsort", "both"], default="both")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "../../shared/data"))
    ap.add_argument("--seq", default="MOT17-04-FRCNN")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dim", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each; the fastest counts")
    ap.add_argument("--skip-original", action="store_true")
    ap.add_argument("--baseline", help="another kestrel binary (e.g. main's) run alternately with --kestrel "
                    "on the same inputs: adds its frames/s and the speed-up k/base")
    ap.add_argument("--no-equal-work", dest="equal_work", action="store_false",
                    help="skip the rows with a constant 1-wide feature (deepsort only)")
    args = ap.parse_args()
    pin_one_core()
    tmp = tempfile.mkdtemp(prefix="bench_appearance_")
    inputs = [
        ("vtest795 (OSNet)", os.path.join(args.data, "reference/vtest_features/vtest795_yolox_osnet.npy")),
        (f"{args.seq} val-half (random {args.dim}-d, seed {args.seed})",
         mot17_npy(args.data, args.seq, args.seed, args.dim, os.path.join(tmp, f"{args.seq}.npy"))),
    ]
    if args.equal_work and args.tracker != "botsort":
        for name, npy in list(inputs):
            arr = np.load(npy)
            one = os.path.join(tmp, os.path.basename(npy).replace(".npy", "_1d.npy"))
            np.save(one, np.c_[arr[:, :10], np.ones(len(arr))].astype(np.float32), allow_pickle=False)
            inputs.append((name.split(" (")[0] + " (1-d const)", one))
    trackers = ["deepsort", "botsort"] if args.tracker == "both" else [args.tracker]
    if "deepsort" in trackers and not args.skip_original and not args.deep_sort:
        ap.error("--deep-sort DIR is needed for the original DeepSORT (or give --skip-original)")
    base_cols = f" {'baseline fps':>13} {'k/base':>7}" if args.baseline else ""
    print(f"{'tracker':9} {'input':44} {'frames':>6} {'kestrel fps':>12} {'trackforge fps':>15} "
          f"{'original fps':>13} {'k/tf':>7} {'k/orig':>8}{base_cols}  goals")
    best = lambda f: min((f() for _ in range(args.repeat)), key=lambda r: r[1])
    for tracker in trackers:
        for name, npy in inputs:
            arr = np.load(npy)
            if args.baseline:
                # Alternated, so that both see the same load; the fastest of each counts.
                runs = [(run_kestrel(args.kestrel, npy, tmp, tracker), run_kestrel(args.baseline, npy, tmp, tracker))
                        for _ in range(args.repeat)]
                kf, ks = min((r[0] for r in runs), key=lambda r: r[1])
                bf, bs = min((r[1] for r in runs), key=lambda r: r[1])
            else:
                kf, ks = best(lambda: run_kestrel(args.kestrel, npy, tmp, tracker))
            if tracker == "deepsort":
                tf, ts = best(lambda: run_trackforge(arr))
            else:
                tf, ts = best(lambda: run_trackforge_botsort(arr))
            if tracker == "botsort" and "1-d" in name:
                continue
            if tracker == "botsort" or args.skip_original or "1-d" in name:
                of, os_ = 0, float("nan")
            else:
                of, os_ = run_original(args.deep_sort, npy)
            k, t, o = kf / ks, tf / ts, of / os_
            goals = f"{'2x tf ' + ('met' if k / t >= 2 else 'NOT met'):14}"
            if o == o:
                goals += f" 50x orig {'met' if k / o >= 50 else 'NOT met'}"
            base = f" {bf / bs:13.0f} {k / (bf / bs):7.2f}" if args.baseline else ""
            print(f"{tracker:9} {name:44} {kf:6d} {k:12.0f} {t:15.0f} {o:13.1f} {k / t:7.2f} {k / o:8.1f}{base}  "
                  f"{goals}", flush=True)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

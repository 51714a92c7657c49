#!/usr/bin/env python3
"""ByteTrack update calls from Python: kestrel against trackforge, edgefirst-tracker and roboflow trackers.

Every library gets the same frames (the 7 MOT17 val-half sequences' public detections, every frame from the
first to the last detection frame), each in the input form it takes, prepared before timing: only the
update calls are timed. Each library runs ``--repeat`` times on one pinned core in this one process and
the best total is kept; the table gives the totals, the time per frame and each one's ratio to kestrel.

    python scripts/bench_python.py [--data ../shared/data] [--repeat 3] [--cpu 0]

Libraries that are not installed are listed as such. Their trackers are ByteTrack variants with their
own parameters (thresholds set to ByteTrack's MOT17 ones where a library has them); the figures compare
the cost of a frame, not the tracks.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

SEQS = ["MOT17-02-FRCNN", "MOT17-04-FRCNN", "MOT17-05-FRCNN", "MOT17-09-FRCNN",
        "MOT17-10-FRCNN", "MOT17-11-FRCNN", "MOT17-13-FRCNN"]


def load(data: Path):
    """Per sequence, per frame: (xyxy float64 (N, 4), scores float64 (N,))."""
    out = []
    for seq in SEQS:
        det = np.loadtxt(data / f"MOT17/val_half/{seq}/det/det.txt", delimiter=",", ndmin=2)
        det = det[np.argsort(det[:, 0], kind="stable")]
        fr = det[:, 0].astype(int)
        first, last = fr.min(), fr.max()
        starts = np.searchsorted(fr, np.arange(first, last + 2))
        frames = []
        for k in range(last - first + 1):
            r = det[starts[k]:starts[k + 1]]
            xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1)
            frames.append((np.ascontiguousarray(xyxy), np.ascontiguousarray(r[:, 6])))
        out.append(frames)
    return out


def bench_kestrel(seqs):
    import kestrel
    inputs = seqs
    def run():
        n = 0
        for frames in inputs:
            t = kestrel.ByteTrack(track_thresh=0.6, match_thresh=0.9)
            for xyxy, scores in frames:
                n += len(t.update(xyxy, scores))
        return n
    return run


def bench_trackforge(seqs):
    import trackforge
    inputs = [[[([float(x1), float(y1), float(x2 - x1), float(y2 - y1)], float(s), 0)
                for (x1, y1, x2, y2), s in zip(xyxy, scores)] for xyxy, scores in frames] for frames in seqs]
    def run():
        n = 0
        for frames in inputs:
            t = trackforge.BYTETRACK(track_thresh=0.6, match_thresh=0.9, det_thresh=0.7)
            for dets in frames:
                n += len(t.update(dets))
        return n
    return run


def bench_edgefirst(seqs):
    from edgefirst.tracker import ByteTrack
    inputs = [[(xyxy.astype(np.float32), scores.astype(np.float32), np.zeros(len(scores), dtype=np.uint64))
               for xyxy, scores in frames] for frames in seqs]
    def run():
        n = 0
        for frames in inputs:
            t = ByteTrack(high_conf=0.6)
            for k, (b, s, l) in enumerate(frames):
                n += len(t.update(b, s, l, k * 33_333_333))
        return n
    return run


def bench_roboflow(seqs):
    import supervision as sv
    from trackers import ByteTrackTracker
    inputs = [[sv.Detections(xyxy=xyxy, confidence=scores) for xyxy, scores in frames] for frames in seqs]
    def run():
        n = 0
        for frames in inputs:
            t = ByteTrackTracker(high_conf_det_threshold=0.6, track_activation_threshold=0.7)
            for d in frames:
                n += len(t.update(d))
        return n
    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    repo = Path(__file__).resolve().parents[1]
    ap.add_argument("--data", type=Path, default=repo.parent / "shared" / "data")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=None, help="pin to this core (default: the first allowed)")
    a = ap.parse_args()
    cpu = a.cpu if a.cpu is not None else min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    seqs = load(a.data)
    n_frames = sum(len(f) for f in seqs)
    print(f"{n_frames} frames, {sum(len(x) for f in seqs for x, _ in f)} detections; core {cpu}; best of {a.repeat}")
    results = {}
    for name, make in [("kestrel", bench_kestrel), ("trackforge", bench_trackforge),
                       ("edgefirst-tracker", bench_edgefirst), ("roboflow trackers", bench_roboflow)]:
        try:
            run = make(seqs)
        except ImportError as e:
            print(f"{name:18} not installed ({e})")
            continue
        best = float("inf")
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - t0)
        results[name] = best
    base = results.get("kestrel")
    print(f"{'library':18} {'total s':>9} {'us/frame':>9} {'x kestrel':>10}")
    for name, s in results.items():
        ratio = f"{s / base:10.1f}" if base else "         -"
        print(f"{name:18} {s:9.3f} {1e6 * s / n_frames:9.1f} {ratio}")


if __name__ == "__main__":
    sys.exit(main())

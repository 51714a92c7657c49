#!/usr/bin/env python3
"""Time OpenCV's corners and pyramidal LK with the protocol of `kestrel bench flow`, for side-by-side ratios.

For every consecutive frame pair of --frames (name order): goodFeaturesToTrack on the first frame (--points
corners, quality 0.01, distance 7, block 7) and calcOpticalFlowPyrLK of those corners into the second frame
(21x21 window, 3 levels, 30 iterations / eps 0.01), single-threaded (cv2.setNumThreads(1)); each call is
timed as the best of --repeats, then the median over pairs is reported. Frames are read with
cv2.IMREAD_GRAYSCALE (for PNG frames the pixels are exactly kestrel's; for JPEGs the decoders differ slightly).

Writes JSON comparable to kestrel's: {"pairs", "points", "corners_ms", "lk_ms", ...} where
  lk_ms            calcOpticalFlowPyrLK(prevImg, nextImg, ...): builds both pyramids and tracks (the call
                   the issue's 10.8 ms refers to);
  pyramid_ms       buildOpticalFlowPyramid of one frame with derivatives (the Python binding cannot pass
                   prebuilt pyramids back to calcOpticalFlowPyrLK, so OpenCV always pays for both).

With --kestrel BIN, also runs `BIN bench flow` with the same frames, points, repeats, pair limit and clock
(single-threaded) right after OpenCV and prints the medians and kestrel/OpenCV ratios side by side (stderr,
after the JSON), for a quiet rerun: `--quiet` drops the JSON from stdout so only the table is printed.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import cv2


CLOCK = time.perf_counter


def best_of(repeats, f):
    best = float("inf")
    for _ in range(max(1, repeats)):
        t = CLOCK()
        f()
        best = min(best, (CLOCK() - t) * 1e3)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", required=True, help="folder of frames (jpg/png/bmp), name order")
    ap.add_argument("--points", type=int, default=500, help="corners per pair (default 500)")
    ap.add_argument("--repeats", type=int, default=3, help="calls per pair, fastest counts (default 3)")
    ap.add_argument("--max-pairs", type=int, default=None, help="use at most this many pairs")
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                    help="wall: elapsed time (default); cpu: this thread's CPU time (loaded machines)")
    ap.add_argument("--json", default=None, help="write the figures here")
    ap.add_argument("--kestrel", default=None, metavar="BIN",
                    help="also run `BIN bench flow` on the same frames and print the ratios side by side")
    ap.add_argument("--quiet", action="store_true", help="do not print the JSON (the table still prints)")
    a = ap.parse_args()
    global CLOCK
    CLOCK = time.thread_time if a.clock == "cpu" else time.perf_counter

    cv2.setNumThreads(1)
    exts = (".jpg", ".jpeg", ".png", ".bmp")
    names = sorted(n for n in os.listdir(a.frames) if n.lower().endswith(exts))
    if a.max_pairs is not None:
        names = names[: a.max_pairs + 1]
    frames = [cv2.imread(os.path.join(a.frames, n), cv2.IMREAD_GRAYSCALE) for n in names]
    if len(frames) < 2 or any(f is None for f in frames):
        sys.exit(f"{a.frames}: need at least 2 readable frames")

    win, levels = (21, 21), 3
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    c_ms, lk_ms, pyr_ms = [], [], []
    total, tracked = 0, 0
    for i in range(len(frames) - 1):
        prev, nxt = frames[i], frames[i + 1]
        box = {}

        def corners():
            box["c"] = cv2.goodFeaturesToTrack(prev, a.points, 0.01, 7, blockSize=7)

        c_ms.append(best_of(a.repeats, corners))
        pts = box["c"]
        if pts is None:
            continue

        def lk():
            box["r"] = cv2.calcOpticalFlowPyrLK(prev, nxt, pts, None, winSize=win, maxLevel=levels, criteria=crit)

        lk_ms.append(best_of(a.repeats, lk))
        _, st, _ = box["r"]
        total += len(st)
        tracked += int(st.sum())

        pyr_ms.append(best_of(a.repeats, lambda: cv2.buildOpticalFlowPyramid(nxt, win, levels, withDerivatives=True)))

    out = {
        "implementation": f"opencv {cv2.__version__}",
        "frames": a.frames,
        "width": int(frames[0].shape[1]),
        "height": int(frames[0].shape[0]),
        "pairs": len(frames) - 1,
        "points": a.points,
        "threads": 1,
        "repeats": a.repeats,
        "clock": a.clock,
        "mean_corners": total / max(1, len(lk_ms)),
        "tracked_fraction": tracked / total if total else 0.0,
        "corners_ms": statistics.median(c_ms),
        "lk_ms": statistics.median(lk_ms),
        "pyramid_ms": statistics.median(pyr_ms),
    }
    if a.kestrel:
        k = bench_kestrel(a)
        out["kestrel"] = k
        print_ratios(out, k)
    text = json.dumps(out, indent=2)
    if not a.quiet:
        print(text)
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as f:
            f.write(text + "\n")
        os.replace(tmp, a.json)


def bench_kestrel(a):
    """`kestrel bench flow` with this run's settings; its JSON."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "k.json")
        cmd = [a.kestrel, "bench", "flow", "--frames", a.frames, "--points", str(a.points), "--threads", "1",
               "--repeats", str(a.repeats), "--clock", a.clock, "--json", path]
        if a.max_pairs is not None:
            cmd += ["--max-pairs", str(a.max_pairs)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"kestrel bench flow failed: {r.stderr.strip()}")
        with open(path) as f:
            return json.load(f)


def print_ratios(o, k):
    """OpenCV and kestrel medians with kestrel/OpenCV ratios (the issue's goal: <= 0.5 for corners and LK)."""
    rows = [
        ("corners", "corners_ms", "corners_ms"),
        ("LK (next pyramid + track)", "lk_ms", "lk_ms"),
        ("LK, both pyramids", "lk_ms", "lk_both_pyramids_ms"),
    ]
    print(f"{o['points']} points, {o['pairs']} pairs, {o['clock']} clock, one thread", file=sys.stderr)
    print(f"{'':<26} {'opencv ms':>10} {'kestrel ms':>11} {'ratio':>7}", file=sys.stderr)
    for name, ok, kk in rows:
        if kk in k and o.get(ok):
            print(f"{name:<26} {o[ok]:>10.3f} {k[kk]:>11.3f} {k[kk] / o[ok]:>6.3f}x", file=sys.stderr)


if __name__ == "__main__":
    main()

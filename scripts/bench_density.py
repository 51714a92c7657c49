#!/usr/bin/env python3
"""Tracker speed against crowd density: kestrel and trackforge on the same MOT detection files.

For each density (objects per frame) and source, `kestrel bench track` builds the crowd, writes it as a
MOTChallenge detection file and times its tracker on it; trackforge (PyPI) is then timed on that very file.
Sources: MOT20-01's visible pedestrians (the N smallest identities per frame; only densities MOT20-01 has in
every frame, i.e. up to 34) and kestrel's seeded synthetic crowd (every density). Both sides time only the
tracker's per-frame update calls over preloaded detections, a fresh tracker per pass, fastest of --passes.
trackforge's calls include the Python binding's conversion of each frame's list, which is part of using it.

Prints frames/s and microseconds per object per tracker side by side with the ratio kestrel / trackforge in
frames/s, writes the table as JSON and plots microseconds per object against density (matplotlib).

Run it on a quiet machine, one core each, from the repository root:

    cargo build --release
    taskset -c 0 python3 scripts/bench_density.py --out bench-density

With --baseline OTHER_KESTREL (an earlier build), that binary is timed on the same files too and the table
gains its frames/s, its ratio to trackforge and the speed-up new / baseline, side by side. With --callgrind,
both binaries (or the one) are also run under `valgrind --tool=callgrind` (--callgrind-frames frames, one
pass; whole process) and the instruction counts are printed: they do not depend on the machine's load.

Parameters: each tracker's defaults on both sides (SORT max_age 1, min_hits 3, IoU 0.3; ByteTrack
track_thresh 0.5, match_thresh 0.8, buffer 30; OC-SORT max_age 30, min_hits 3, IoU 0.3, delta_t 3, inertia
0.2), except kestrel's OC-SORT det_thresh = 0, since trackforge's OC-SORT keeps every detection.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

MOT20_MIN_PER_FRAME = 34  # visible pedestrians in MOT20-01's sparsest frame

KESTREL_SET = {"ocsort": ["det_thresh=0"], "sort": [], "bytetrack": []}


def read_dets(path):
    """Frames of ([x, y, w, h], score, class) tuples, as trackforge's update takes them, frame order."""
    frames = {}
    with open(path) as f:
        for line in f:
            c = line.split(",")
            if len(c) < 7:
                continue
            frames.setdefault(int(c[0]), []).append(
                ([float(c[2]), float(c[3]), float(c[4]), float(c[5])], float(c[6]), 0)
            )
    if not frames:
        sys.exit(f"{path}: no detections")
    lo, hi = min(frames), max(frames)
    return [frames.get(k, []) for k in range(lo, hi + 1)]


def time_trackforge(name, frames, passes):
    import trackforge

    make = {"bytetrack": trackforge.BYTETRACK, "sort": trackforge.SORT, "ocsort": trackforge.OCSORT}[name]
    times, reported = [], 0
    for _ in range(passes):
        t = make()
        reported = 0
        start = time.perf_counter()
        for d in frames:
            reported += len(t.update(d))
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), reported


def bench_args(args, tracker, source, density):
    cmd = ["bench", "track", "--tracker", tracker, "--density", str(density)]
    if source == "mot20":
        cmd += ["--mot20-gt", str(args.data / "MOT20/train/MOT20-01/gt/gt.txt")]
    for s in KESTREL_SET[tracker]:
        cmd += ["--set", s]
    return cmd


def callgrind_count(binary, args, tracker, source, density):
    """Instructions of one `kestrel bench track` run under callgrind (whole process)."""
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", binary] + \
        bench_args(args, tracker, source, density) + ["--frames", str(args.callgrind_frames), "--passes", "1"]
    out = subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True).stderr
    for line in out.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1].strip())
    sys.exit(f"no instruction count from: {' '.join(cmd)}")


def run_kestrel(args, tracker, source, density, dets_path, json_path, binary=None):
    cmd = [binary or args.kestrel, "bench", "track", "--tracker", tracker, "--density", str(density),
           "--passes", str(args.passes), "--frames", str(args.frames), "--json", str(json_path)]
    if source == "mot20":
        cmd += ["--mot20-gt", str(args.data / "MOT20/train/MOT20-01/gt/gt.txt")]
    if not dets_path.exists():
        cmd += ["--write-dets", str(dets_path)]
    for s in KESTREL_SET[tracker]:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return json.loads(json_path.read_text())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--kestrel", default=f"{target}/release/kestrel")
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--densities", default="5,20,50,100,200,500")
    ap.add_argument("--trackers", default="bytetrack,sort,ocsort")
    ap.add_argument("--frames", type=int, default=500, help="frames of each synthetic crowd")
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--no-peer", action="store_true", help="kestrel only (no trackforge)")
    ap.add_argument("--baseline", help="an earlier kestrel binary to time on the same files, side by side")
    ap.add_argument("--callgrind", action="store_true", help="also count instructions under callgrind")
    ap.add_argument("--callgrind-frames", type=int, default=100)
    ap.add_argument("--out", type=Path, default=Path("bench-density"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    densities = [int(d) for d in args.densities.split(",")]
    trackers = args.trackers.split(",")
    have_mot20 = (args.data / "MOT20/train/MOT20-01/gt/gt.txt").is_file()
    if not have_mot20:
        print(f"note: {args.data}/MOT20/train/MOT20-01/gt/gt.txt not found; synthetic crowds only")

    rows = []
    head = (f"{'tracker':<10} {'source':<10} {'dens':>5} {'obj/fr':>7} {'kestrel f/s':>12} {'us/obj':>8} "
            f"{'peer f/s':>10} {'us/obj':>8} {'ratio':>7}")
    if args.baseline:
        head += f" {'base f/s':>10} {'ratio':>7} {'new/base':>8}"
    if args.callgrind:
        head += f" {'Ir new':>14}" + (f" {'Ir base':>14} {'base/new':>8}" if args.baseline else "")
    print(head + "  reported k/p")
    for source in ["mot20", "synthetic"]:
        for n in densities:
            if source == "mot20" and (not have_mot20 or n > MOT20_MIN_PER_FRAME):
                continue
            dets_path = args.out / f"{source}-{n}.txt"
            for tr in trackers:
                k = run_kestrel(args, tr, source, n, dets_path, args.out / f"kestrel-{tr}-{source}-{n}.json")
                row = {"tracker": tr, "source": source, "density": n, "kestrel": k}
                line = (f"{tr:<10} {source:<10} {n:>5} {k['objects_per_frame']:>7.1f} "
                        f"{k['frames_per_second']:>12.0f} {k['us_per_object']:>8.3f}")
                tail = ""
                peer_fps = None
                if not args.no_peer:
                    frames = read_dets(dets_path)
                    best, med, reported = time_trackforge(tr, frames, args.passes)
                    peer = {"best_seconds": best, "median_seconds": med, "reported_tracks": reported,
                            "frames_per_second": len(frames) / best,
                            "us_per_object": 1e6 * best / max(1, k["detections"])}
                    row["trackforge"] = peer
                    peer_fps = peer["frames_per_second"]
                    row["ratio"] = k["frames_per_second"] / peer_fps
                    line += (f" {peer['frames_per_second']:>10.0f} {peer['us_per_object']:>8.3f} "
                             f"{row['ratio']:>6.2f}x")
                    tail = f"  {k['reported_tracks']}/{reported}"
                if args.baseline:
                    b = run_kestrel(args, tr, source, n, dets_path,
                                    args.out / f"baseline-{tr}-{source}-{n}.json", args.baseline)
                    if b["reported_tracks"] != k["reported_tracks"]:
                        sys.exit(f"{tr} {source} {n}: the baseline reported {b['reported_tracks']} tracks, "
                                 f"the new binary {k['reported_tracks']}")
                    row["baseline"] = b
                    row["speedup"] = k["frames_per_second"] / b["frames_per_second"]
                    base_ratio = f"{b['frames_per_second'] / peer_fps:>6.2f}x" if peer_fps else f"{'-':>7}"
                    line += f" {b['frames_per_second']:>10.0f} {base_ratio} {row['speedup']:>7.2f}x"
                if args.callgrind:
                    ir = callgrind_count(args.kestrel, args, tr, source, n)
                    row["instructions"] = ir
                    line += f" {ir:>14,}"
                    if args.baseline:
                        ir_b = callgrind_count(args.baseline, args, tr, source, n)
                        row["baseline_instructions"] = ir_b
                        line += f" {ir_b:>14,} {ir_b / ir:>7.2f}x"
                print(line + tail, flush=True)
                rows.append(row)
    (args.out / "density.json").write_text(json.dumps(rows, indent=1) + "\n")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not found: no plot")
        return
    fig, ax = plt.subplots(figsize=(8, 5))
    for tr in trackers:
        pts = [(r["density"], r["kestrel"]["us_per_object"]) for r in rows
               if r["tracker"] == tr and r["source"] == "synthetic"]
        if pts:
            ax.plot(*zip(*pts), marker="o", label=f"kestrel {tr}")
        pts = [(r["density"], r["trackforge"]["us_per_object"]) for r in rows
               if r["tracker"] == tr and r["source"] == "synthetic" and "trackforge" in r]
        if pts:
            ax.plot(*zip(*pts), marker="x", linestyle="--", label=f"trackforge {tr}")
    ax.set_xscale("log")
    ax.set_xlabel("objects per frame (synthetic crowd, 1920 x 1080)")
    ax.set_ylabel("microseconds per object")
    ax.set_title("Tracker cost per object against density (flat = linear total cost)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "density.png", dpi=110)
    print(f"wrote {args.out / 'density.json'} and {args.out / 'density.png'}")


if __name__ == "__main__":
    main()

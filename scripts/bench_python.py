#!/usr/bin/env python3
"""ByteTrack from Python: kestrel against trackforge, edgefirst-tracker and roboflow trackers, side by side.

Every library gets the same frames: the 7 MOT17 val-half sequences' public detections, every frame from
the first to the last detection frame, one fresh tracker per sequence. Two jobs are timed, each per frame:

- ``numpy -> ids``: what a user's loop does. A detector's output, (N, 4) float64 xyxy boxes and (N,)
  float64 scores, goes into the library in the form it takes (the conversion is timed: trackforge's
  list of (tlwh, score, class) tuples, edgefirst's float32 arrays with labels and a timestamp, roboflow's
  ``sv.Detections``), and the frame's track boxes and ids are read out of what it returns (kestrel's
  columns, trackforge's tuples, edgefirst's ``TrackInfo`` attributes, roboflow's ``xyxy`` and
  ``tracker_id``).
- ``update only``: each library's input prepared in its own form before timing, its result not read:
  the ``update`` call alone.

Each job runs ``--repeat`` passes on one pinned core in this one process. Two figures per job: the best
pass (the fastest total), and the sum over frames of each frame's fastest pass, which a busy machine
disturbs much less (a frame that another process interrupted in one pass is clean in another). Ratios are
each library's time over kestrel's. With ``--kestrel-bin`` (default: ``$CARGO_TARGET_DIR/release/kestrel``
or ``target/release/kestrel`` when present), ``kestrel bench track`` gives the same frames' ByteTrack
``update`` time from Rust, no Python at all: kestrel's floor.

    taskset -c 0 python scripts/bench_python.py [--data ../shared/data] [--repeat 5] [--cpu 0]

Libraries that are not installed are listed as such. Their trackers are ByteTrack variants with their
own parameters (thresholds set to ByteTrack's MOT17 ones where a library has them); the figures compare
the cost of a frame, not the tracks.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SEQS = ["MOT17-02-FRCNN", "MOT17-04-FRCNN", "MOT17-05-FRCNN", "MOT17-09-FRCNN",
        "MOT17-10-FRCNN", "MOT17-11-FRCNN", "MOT17-13-FRCNN"]

# ByteTrack's MOT17 settings (the original's track_thresh and match_thresh; a new track needs
# track_thresh + 0.1), given to each library under its own names.
TRACK_THRESH, MATCH_THRESH = 0.6, 0.9


def load(data: Path):
    """Per sequence, per frame: (xyxy float64 (N, 4), scores float64 (N,)), C-contiguous."""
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


# Each library: (new tracker, native input of one frame from the arrays, update on a native input, the
# frame's boxes and ids from update's result).


def lib_kestrel():
    import kestrel

    def new():
        return kestrel.ByteTrack(track_thresh=TRACK_THRESH, match_thresh=MATCH_THRESH)

    def native(xyxy, scores):
        return xyxy, scores

    def update(t, k, inp):
        return t.update(*inp)

    def read(rows):
        return rows[:, :4], rows[:, 4]

    return new, native, update, read


def lib_trackforge():
    import trackforge

    def new():
        return trackforge.BYTETRACK(track_thresh=TRACK_THRESH, match_thresh=MATCH_THRESH,
                                    det_thresh=TRACK_THRESH + 0.1)

    def native(xyxy, scores):
        tlwh = np.concatenate([xyxy[:, :2], xyxy[:, 2:] - xyxy[:, :2]], axis=1)
        return list(zip(tlwh.tolist(), scores.tolist(), [0] * len(scores)))

    def update(t, k, inp):
        return t.update(inp)

    def read(tracks):
        # (id, tlwh, score, class, detection index) tuples.
        return [tr[1] for tr in tracks], [tr[0] for tr in tracks]

    return new, native, update, read


def lib_edgefirst():
    from edgefirst.tracker import ByteTrack

    def new():
        return ByteTrack(high_conf=TRACK_THRESH)

    def native(xyxy, scores):
        return xyxy.astype(np.float32), scores.astype(np.float32), np.zeros(len(scores), dtype=np.uint64)

    def update(t, k, inp):
        return t.update(*inp, k * 33_333_333)

    def read(infos):
        # One entry per detection: its track (a TrackInfo) or None.
        tracks = [ti for ti in infos if ti is not None]
        return [ti.tracked_location for ti in tracks], [ti.uuid for ti in tracks]

    return new, native, update, read


def lib_roboflow():
    import supervision as sv
    from trackers import ByteTrackTracker

    def new():
        return ByteTrackTracker(high_conf_det_threshold=TRACK_THRESH,
                                track_activation_threshold=TRACK_THRESH + 0.1)

    def native(xyxy, scores):
        return sv.Detections(xyxy=xyxy, confidence=scores)

    def update(t, k, inp):
        return t.update(inp)

    def read(d):
        return d.xyxy, d.tracker_id

    return new, native, update, read


LIBS = [("kestrel", lib_kestrel), ("trackforge", lib_trackforge),
        ("edgefirst-tracker", lib_edgefirst), ("roboflow trackers", lib_roboflow)]


def time_job(seqs, lib, job, repeat):
    """Per pass and per frame, the seconds of ``job`` (``user`` or ``update``) for library ``lib``:
    a (repeat, frames) array."""
    new, native, update, read = lib
    clock = time.perf_counter
    if job == "update":
        inputs = [[native(x, s) for x, s in frames] for frames in seqs]
    n = sum(len(f) for f in seqs)
    out = np.empty((repeat, n))
    for p in range(repeat):
        j = 0
        for q, frames in enumerate(seqs):
            t = new()
            if job == "update":
                for k, inp in enumerate(inputs[q]):
                    t0 = clock()
                    update(t, k, inp)
                    out[p, j] = clock() - t0
                    j += 1
            else:
                for k, (x, s) in enumerate(frames):
                    t0 = clock()
                    read(update(t, k, native(x, s)))
                    out[p, j] = clock() - t0
                    j += 1
    return out


def rust_floor(binary, data, cpu):
    """Seconds of ByteTrack's update calls on the same frames from Rust (``kestrel bench track``, the
    fastest of 5 passes per sequence, summed), or None when the binary fails."""
    total = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for seq in SEQS:
            out = Path(tmp) / f"{seq}.json"
            cmd = ["taskset", "-c", str(cpu), str(binary), "bench", "track",
                   "--dets", str(data / f"MOT17/val_half/{seq}/det/det.txt"),
                   "--set", f"track_thresh={TRACK_THRESH}", "--set", f"match_thresh={MATCH_THRESH}",
                   "--passes", "5", "--json", str(out)]
            if shutil.which("taskset") is None:
                cmd = cmd[3:]
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                print(f"kestrel bench track failed ({binary}): {r.stderr.strip()}", file=sys.stderr)
                return None
            total += json.loads(out.read_text())["best_seconds"]
    return total


def default_binary(repo: Path):
    for d in [os.environ.get("CARGO_TARGET_DIR"), repo / "target"]:
        if d and (Path(d) / "release" / "kestrel").is_file():
            return Path(d) / "release" / "kestrel"
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    repo = Path(__file__).resolve().parents[1]
    ap.add_argument("--data", type=Path, default=repo.parent / "shared" / "data")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cpu", type=int, default=None, help="pin to this core (default: the first allowed)")
    ap.add_argument("--only", nargs="*", default=None,
                    help="libraries to run (default: all): kestrel, trackforge, edgefirst-tracker, "
                         "'roboflow trackers', and 'rust' for the Rust floor")
    ap.add_argument("--kestrel-bin", type=Path, default=None,
                    help="kestrel's CLI for the Rust floor (default: the release build when present)")
    a = ap.parse_args()
    cpu = a.cpu if a.cpu is not None else min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    seqs = load(a.data)
    n_frames = sum(len(f) for f in seqs)
    print(f"{n_frames} frames, {sum(len(x) for f in seqs for x, _ in f)} detections; core {cpu}; "
          f"{a.repeat} passes; load average {os.getloadavg()[0]:.2f}")
    jobs = [("user", "numpy -> ids"), ("update", "update only")]
    fig = {}
    for name, make in LIBS:
        if a.only is not None and name not in a.only:
            continue
        try:
            lib = make()
        except ImportError as e:
            print(f"{name:18} not installed ({e})")
            continue
        for job, _ in jobs:
            t = time_job(seqs, lib, job, a.repeat)
            fig[(name, job)] = (t.sum(axis=1).min(), t.min(axis=0).sum())
    binary = a.kestrel_bin or default_binary(repo)
    want_floor = a.only is None or "rust" in a.only
    floor = rust_floor(binary, a.data, cpu) if binary and want_floor else None
    names = [n for n, _ in LIBS if (n, "user") in fig]
    head = f"{'us/frame (x kestrel)':24}"
    for _, label in jobs:
        head += f" | {label + ': best pass':>26} {'per-frame minima':>18}"
    print(head)
    for name in names:
        line = f"{name:24}"
        for job, _ in jobs:
            for i in range(2):
                s, base = fig[(name, job)][i], fig.get(("kestrel", job), (None, None))[i]
                ratio = f"({s / base:6.1f}x)" if base else ""
                line += (" | " if i == 0 else " ") + f"{1e6 * s / n_frames:{17 if i == 0 else 9}.2f} {ratio:>8}"
        print(line)
    if floor is not None:
        # One figure, comparable with the best-pass columns (bench track keeps each sequence's best pass).
        base = fig.get(("kestrel", "update"), (None, None))[0]
        ratio = f"({floor / base:6.2f}x)" if base else ""
        line = f"{'kestrel, Rust alone':24} | {'-':>17} {'':8} {'-':>9} {'':8} | {1e6 * floor / n_frames:17.2f} {ratio:>8}"
        print(line + f" {'-':>9}   (kestrel bench track, best of 5 per sequence: no Python)")
    elif binary is None and want_floor:
        print("kestrel, Rust alone: no kestrel binary (cargo build --release --bin kestrel, or --kestrel-bin)")

if __name__ == "__main__":
    sys.exit(main())

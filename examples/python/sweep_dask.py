#!/usr/bin/env python3
"""A ByteTrack parameter sweep over the MOT17 val-half sequences on a Dask ``LocalCluster``.

Each setting (track_thresh x match_thresh) is one task: a worker process runs kestrel's ByteTrack over
every sequence, writes the MOTChallenge result files and scores them with ``kestrel.eval_mot`` (TrackEval's
numbers); the client gathers one row per setting. Nothing here is Dask-specific but ``client.map``: the
same ``run_setting`` runs serially (``--serial``) with exactly the same results.

    python examples/python/sweep_dask.py [--data ../shared/data] [--workers 2] [--serial]

Requires ``dask[distributed]`` (``pip install "dask[distributed]"``) and the kestrel package.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

import kestrel

SEQUENCES = [
    "MOT17-02-FRCNN", "MOT17-04-FRCNN", "MOT17-05-FRCNN", "MOT17-09-FRCNN",
    "MOT17-10-FRCNN", "MOT17-11-FRCNN", "MOT17-13-FRCNN",
]

#: The default grid: ByteTrack's MOT17 setting (0.6, 0.9) and its neighbours.
GRID = {"track_thresh": [0.5, 0.6, 0.7], "match_thresh": [0.8, 0.9]}


def frame_rate(seq_dir: Path) -> float:
    """``frameRate`` from the sequence's seqinfo.ini."""
    for line in (seq_dir / "seqinfo.ini").read_text().splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "frameRate":
            return float(value)
    raise ValueError(f"{seq_dir / 'seqinfo.ini'}: no frameRate")


def track_sequence(seq_dir: Path, params: dict) -> list[str]:
    """ByteTrack with ``params`` over one sequence's public detections: MOTChallenge result lines."""
    det = np.loadtxt(seq_dir / "det" / "det.txt", delimiter=",", ndmin=2)
    det = det[np.argsort(det[:, 0], kind="stable")]
    frames = det[:, 0].astype(np.int64)
    first, last = int(frames.min()), int(frames.max())
    starts = np.searchsorted(frames, np.arange(first, last + 2))
    tracker = kestrel.ByteTrack(frame_rate=frame_rate(seq_dir), min_box_area=100, **params)
    lines = []
    for k, f in enumerate(range(first, last + 1)):
        r = det[starts[k] : starts[k + 1]]
        xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], axis=1)
        for x1, y1, x2, y2, tid, score, _cls, _di in tracker.update(xyxy, r[:, 6]):
            lines.append(f"{f},{int(tid)},{x1:.2f},{y1:.2f},{x2 - x1:.2f},{y2 - y1:.2f},{score:.2f},-1,-1,-1\n")
    return lines


def run_setting(data: str, out_root: str, params: dict, sequences: Sequence[str] = SEQUENCES) -> dict:
    """One task: ``params`` over ``sequences``, scored. Returns the setting with HOTA, MOTA and IDF1 (%)."""
    split = Path(data) / "MOT17" / "val_half"
    name = "_".join(f"{k}{v}" for k, v in sorted(params.items()))
    out = Path(out_root) / name
    out.mkdir(parents=True, exist_ok=True)
    for seq in sequences:
        (out / f"{seq}.txt").write_text("".join(track_sequence(split / seq, params)))
    # One thread: the workers are the parallelism.
    res = kestrel.eval_mot(split, out, "MOT17", sequences=list(sequences), threads=1)["COMBINED"]
    return {
        **params,
        "HOTA": 100.0 * float(np.mean(res["HOTA"]["HOTA"])),
        "MOTA": 100.0 * res["CLEAR"]["MOTA"],
        "IDF1": 100.0 * res["Identity"]["IDF1"],
    }


def settings(grid: dict) -> list[dict]:
    """Every combination of the grid's values, in order."""
    keys = list(grid)
    return [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


def sweep(
    data: str,
    out_root: str,
    grid: dict,
    client=None,
    sequences: Sequence[str] = SEQUENCES,
    timeout: Optional[float] = None,
) -> list[dict]:
    """The grid's rows, in grid order: on ``client``'s workers (a ``dask.distributed.Client``), or here
    when it is None; ``timeout`` seconds at most per setting's result (None: no limit)."""
    todo = settings(grid)
    if client is None:
        return [run_setting(data, out_root, p, sequences) for p in todo]
    if __name__ != "__main__":
        # Imported (a test, a notebook): the tasks' functions travel by reference to this module, so the
        # workers get the file (on a script's run they travel by value, from __main__).
        client.upload_file(__file__)
    futures = client.map(run_setting, [data] * len(todo), [out_root] * len(todo), todo, [list(sequences)] * len(todo))
    return [f.result(timeout=timeout) for f in futures]


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[2].parent / "shared" / "data"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial", action="store_true", help="run the settings here, one after the other")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="kestrel_sweep_") as out_root:
        if args.serial:
            rows = sweep(args.data, out_root, GRID)
        else:
            from dask.distributed import Client, LocalCluster

            with LocalCluster(
                n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster, Client(
                cluster
            ) as client:
                rows = sweep(args.data, out_root, GRID, client)
    print(f"{'track_thresh':>12} {'match_thresh':>12} {'HOTA':>8} {'MOTA':>8} {'IDF1':>8}")
    for r in rows:
        print(f"{r['track_thresh']:>12} {r['match_thresh']:>12} {r['HOTA']:8.3f} {r['MOTA']:8.3f} {r['IDF1']:8.3f}")


if __name__ == "__main__":
    main()

"""examples/python/sweep_dask.py: the sweep on a 2-worker Dask LocalCluster gives exactly the serial results."""

import importlib.util
import sys

import numpy as np
import pytest

import kestrel
from conftest import REPO, data, data_dir

distributed = pytest.importorskip("dask.distributed")

# Two short sequences and two settings: seconds, not minutes.
SEQS = ["MOT17-05-FRCNN", "MOT17-09-FRCNN"]
GRID = {"track_thresh": [0.6, 0.7], "match_thresh": [0.9]}


def load_example():
    spec = importlib.util.spec_from_file_location("sweep_dask", REPO / "examples" / "python" / "sweep_dask.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["sweep_dask"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_the_dask_sweep_equals_the_serial_sweep(tmp_path):
    sweep_dask = load_example()
    root = str(data_dir())
    serial = sweep_dask.sweep(root, str(tmp_path / "serial"), GRID, None, SEQS)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster, distributed.Client(cluster) as client:
        parallel = sweep_dask.sweep(root, str(tmp_path / "dask"), GRID, client, SEQS, timeout=120)
        # Both workers took part (one task each is the scheduler's choice, so only that they exist).
        assert len(client.scheduler_info()["workers"]) == 2
    assert parallel == serial
    assert [(r["track_thresh"], r["match_thresh"]) for r in serial] == [(0.6, 0.9), (0.7, 0.9)]
    # The settings matter (the parameters reach the tracker) ...
    assert serial[0]["HOTA"] != serial[1]["HOTA"]
    # ... and ByteTrack's own MOT17 setting scores as the original's output files do on these sequences
    # (the same rows up to the last printed digit).
    ref = kestrel.eval_mot(
        data("MOT17/val_half"),
        data("reference/trackers/MOT17-val_half/bytetrack_original"),
        sequences=SEQS,
    )["COMBINED"]
    assert serial[0]["HOTA"] == pytest.approx(100 * np.mean(ref["HOTA"]["HOTA"]), abs=0.05)
    assert serial[0]["MOTA"] == pytest.approx(100 * ref["CLEAR"]["MOTA"], abs=0.05)
    assert serial[0]["IDF1"] == pytest.approx(100 * ref["Identity"]["IDF1"], abs=0.05)

"""kestrel.eval_mot against TrackEval's own output (reference/trackeval)."""

import json
import math

import pytest

import kestrel
from conftest import data


def close(a, b, path=""):
    if isinstance(b, dict):
        for k, v in b.items():
            assert k in a, f"{path}.{k} missing"
            close(a[k], v, f"{path}.{k}")
    elif isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]")
    elif isinstance(b, float) or isinstance(a, float):
        assert math.isclose(a, b, rel_tol=0, abs_tol=1e-9), f"{path}: {a} vs {b}"
    else:
        assert a == b, f"{path}: {a} vs {b}"


def test_eval_mot_equals_trackeval_on_bytetrack_original():
    ref = json.loads(data("reference/trackeval/bytetrack_original.json").read_text())
    got = kestrel.eval_mot(
        data("MOT17/val_half"), data("reference/trackers/MOT17-val_half/bytetrack_original"), "MOT17"
    )
    assert got["benchmark"] == "MOT17"
    assert set(got["sequences"]) == set(ref["sequences"])
    close(got["sequences"], ref["sequences"], "sequences")
    close(got["COMBINED"], ref["COMBINED"], "COMBINED")


def test_eval_mot_bad_input(tmp_path):
    with pytest.raises(ValueError, match="benchmark"):
        kestrel.eval_mot(tmp_path, tmp_path, "MOT99")
    res = tmp_path / "res"
    res.mkdir()
    (res / "MOT17-02-FRCNN.txt").write_text("1,1,10,10,5\n")
    with pytest.raises(ValueError, match="MOT17-02-FRCNN"):
        kestrel.eval_mot(data("MOT17/val_half"), res, "MOT17")

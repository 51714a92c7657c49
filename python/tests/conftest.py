"""Shared helpers: where the shared data lives, and skipping as the Rust tests do.

Data tests skip (with the reason) when the data is absent, and fail instead when
``KESTREL_REQUIRE_DATA=1`` (set by ``.ci/run``).
"""

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def data_dir() -> Path:
    root = Path(os.environ.get("KESTREL_SHARED_DATA", REPO.parent / "shared" / "data"))
    if not (root / "MANIFEST.md").is_file():
        why = f"shared data not found at {root}"
        if os.environ.get("KESTREL_REQUIRE_DATA") == "1":
            pytest.fail(why + " (KESTREL_REQUIRE_DATA=1)")
        pytest.skip(why)
    return root


def data(rel: str) -> Path:
    p = data_dir() / rel
    if not p.exists():
        why = f"{p} is missing"
        if os.environ.get("KESTREL_REQUIRE_DATA") == "1":
            pytest.fail(why + " (KESTREL_REQUIRE_DATA=1)")
        pytest.skip(why)
    return p


def read_mot(path: Path) -> np.ndarray:
    """A MOTChallenge text file as an (R, >= 7) float64 array."""
    return np.loadtxt(path, delimiter=",", ndmin=2)


def frames_of(det: np.ndarray, first: int, last: int):
    """Per frame from ``first`` to ``last``: (frame, xyxy, scores), boxes from x, y, w, h as kestrel reads them."""
    order = np.argsort(det[:, 0], kind="stable")
    det = det[order]
    frames = det[:, 0].astype(np.int64)
    starts = np.searchsorted(frames, np.arange(first, last + 2))
    for k, f in enumerate(range(first, last + 1)):
        rows = det[starts[k] : starts[k + 1]]
        xyxy = np.stack([rows[:, 2], rows[:, 3], rows[:, 2] + rows[:, 4], rows[:, 3] + rows[:, 5]], axis=1)
        yield f, np.ascontiguousarray(xyxy), np.ascontiguousarray(rows[:, 6])

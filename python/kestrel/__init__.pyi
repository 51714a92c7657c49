from os import PathLike
from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

COLUMNS: tuple[str, ...]

def param_defs(name: str) -> list[tuple[str, str, str, str]]: ...
def tracker_names() -> list[str]: ...

class Tracker:
    def __init__(self, name: str, **params: Any) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def needs_embeddings(self) -> bool: ...
    @property
    def params(self) -> list[tuple[str, str]]: ...
    def update(
        self,
        xyxy: npt.ArrayLike,
        scores: npt.ArrayLike,
        classes: Optional[npt.ArrayLike] = None,
        embeddings: Optional[npt.ArrayLike] = None,
    ) -> npt.NDArray[np.float64]: ...
    def reset(self) -> None: ...

class SORT(Tracker):
    def __init__(self, **params: Any) -> None: ...

class ByteTrack(Tracker):
    def __init__(self, **params: Any) -> None: ...

class OCSORT(Tracker):
    def __init__(self, **params: Any) -> None: ...

class CenterTrack(Tracker):
    def __init__(self, **params: Any) -> None: ...

class DeepSORT(Tracker):
    def __init__(self, **params: Any) -> None: ...

class StrongSORT(Tracker):
    def __init__(self, **params: Any) -> None: ...

def eval_mot(
    gt_dir: PathLike[str] | str,
    results_dir: PathLike[str] | str,
    benchmark: str = "MOT17",
    sequences: Optional[Sequence[str]] = None,
    threads: int = 0,
) -> dict[str, Any]: ...

"""Type stubs of the rotrack Python module."""

from os import PathLike
from typing import Any, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

Region = Union[Sequence[float], Sequence[Tuple[float, float]], npt.NDArray[np.floating[Any]]]
"""``(x, y, w, h)``, 4 corner points ``[(x, y), ...]``, or 8 numbers."""

MODEL_DIR_PARAM: str
"""The parameter that ``model_dir`` sets (the learned presets' ONNX folder)."""

class Estimate:
    """The tracker's estimate for one frame."""

    @property
    def polygon(self) -> npt.NDArray[np.float64]:
        """The 4 corners, a 4x2 float64 array of (x, y)."""
    @property
    def rect(self) -> Tuple[float, float, float, float]:
        """The axis-aligned box ``(x, y, w, h)`` around the target."""
    @property
    def center(self) -> Tuple[float, float]:
        """The centre ``(x, y)``."""
    @property
    def size(self) -> Tuple[float, float]:
        """Width and height along the target's own axes."""
    @property
    def angle_deg(self) -> float:
        """Rotation in degrees, in (-180, 180]."""
    @property
    def confidence(self) -> float:
        """Confidence of the estimate, higher is better."""
    @property
    def lost(self) -> bool:
        """True while the tracker considers the target lost."""

class Tracker:
    """A single-object tracker; one instance follows one target.

    ``preset`` and the dotted keyword parameters are those of ``rotrack track --preset/--set``
    (``Tracker("nano-dsr", model_dir=..., **{"rotation.step_deg": 5})``); unknown names or bad
    values raise ``ValueError``.
    """

    preset: str
    def __init__(
        self,
        preset: str = "default",
        model_dir: Union[str, PathLike[str], None] = None,
        **params: Any,
    ) -> None: ...
    def init(
        self, image: npt.NDArray[np.uint8], region: Region, *, bgr: bool = False
    ) -> None:
        """Starts tracking ``region`` in ``image`` (uint8, H x W x 3 RGB, H x W x 4, or H x W)."""
    def update(self, image: npt.NDArray[np.uint8], *, bgr: bool = False) -> Estimate:
        """Follows the target into ``image``; runs with the GIL released."""

def presets() -> dict[str, dict[str, Any]]:
    """Every preset name mapped to its parameters (dotted keys) and their default values."""

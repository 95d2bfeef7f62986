"""rotrack from Python: OpenCV-style ``Tracker.init(frame, box)`` / ``Tracker.update(frame)``.

Frames are NumPy ``uint8`` arrays, H x W x 3 in RGB order (pass ``bgr=True`` for frames from
OpenCV), H x W x 4 (alpha ignored) or H x W grey. Regions are ``(x, y, w, h)`` or 4 corner points.
"""

import json as _json

from ._rotrack import MODEL_DIR_PARAM, Estimate, Tracker, presets_json as _presets_json

__all__ = ["Estimate", "Tracker", "presets", "MODEL_DIR_PARAM"]


def presets():
    """Every preset name mapped to its parameters (dotted keys) and their default values."""
    return _json.loads(_presets_json())

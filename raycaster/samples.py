"""``Samples``: what tracing a batch of image positions gives (``View.trace``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Samples:
    """The traced values of N samples: t, ids, normals (viewer-facing, float32, 0 at a
    miss), ``value`` the mode's float colour before clamping (float32; None in depth and
    ids modes) and ``rgb`` uint8 (None in depth mode: it needs the whole image);
    ``shadow_rays`` the number of shadow rays cast for them."""

    t: np.ndarray
    ids: np.ndarray
    normals: np.ndarray
    value: np.ndarray | None
    rgb: np.ndarray | None
    shadow_rays: int = 0

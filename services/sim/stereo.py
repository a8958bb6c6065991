"""Head depth from the stereo pair with OpenCV's semi-global block matcher (the real robot's code path).

The simulated pair is ideally rectified: identical pinhole intrinsics, parallel optical axes, the right camera
``baseline`` metres along the left camera's +x. Then ``Z = fx * baseline / disparity``. Pixels without a
confident match (occlusions, the left border the search range cannot cover, texture-less areas) are 0.
"""

from __future__ import annotations

import cv2
import numpy as np


class StereoDepth:
    """SGBM disparity -> metric depth for one rectified pair (images (H, W, 3) uint8, RGB)."""

    def __init__(
        self,
        fx: float,
        baseline_m: float,
        *,
        num_disparities: int = 96,
        block_size: int = 5,
        max_depth_m: float = np.inf,
    ) -> None:
        if fx <= 0 or baseline_m <= 0:
            raise ValueError(f"fx ({fx}) and baseline_m ({baseline_m}) must be > 0")
        self.fx = float(fx)
        self.baseline_m = float(baseline_m)
        self.max_depth_m = max_depth_m
        self.num_disparities = num_disparities
        bs = block_size
        self._sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
            minDisparity=0,
            numDisparities=num_disparities,
            blockSize=bs,
            P1=8 * bs * bs,
            P2=32 * bs * bs,
            disp12MaxDiff=1,
            uniquenessRatio=10,
            speckleWindowSize=100,
            speckleRange=2,
            mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
        )

    @property
    def min_depth_m(self) -> float:
        """Closest measurable depth (largest disparity searched)."""
        return self.fx * self.baseline_m / (self.num_disparities - 1)

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        gl = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
        gr = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
        return self._sgbm.compute(gl, gr).astype(np.float32) / 16.0

    def depth(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        d = self.disparity(left, right)
        out = np.zeros(d.shape, dtype=np.float32)
        ok = d > 0.5
        out[ok] = (self.fx * self.baseline_m / d[ok]).astype(np.float32)
        out[out > self.max_depth_m] = 0.0
        return out

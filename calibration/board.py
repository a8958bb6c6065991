"""ChArUco boards (OpenCV ``cv2.aruco``): build, print, detect.

Board frame (OpenCV >= 4.6): origin at the board's top-left corner as printed, x along the columns, y along the
rows (down the printed image), z into the board; ``board.getChessboardCorners()`` are the inner corners there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from common.calibration import BoardSpec
from common.errors import ConfigError


def _dictionary(name: str) -> cv2.aruco.Dictionary:
    code = getattr(cv2.aruco, name, None)
    if not name.startswith("DICT_") or code is None:
        valid = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
        raise ConfigError(f"unknown ArUco dictionary {name!r}; valid: {', '.join(valid)}")
    return cv2.aruco.getPredefinedDictionary(code)


@lru_cache(maxsize=8)
def make_board(spec: BoardSpec) -> cv2.aruco.CharucoBoard:
    d = _dictionary(spec.dictionary)
    n_markers = (spec.squares_x * spec.squares_y) // 2
    if n_markers > d.bytesList.shape[0]:
        raise ConfigError(f"board needs {n_markers} markers, {spec.dictionary} has {d.bytesList.shape[0]}")
    b = cv2.aruco.CharucoBoard((spec.squares_x, spec.squares_y), spec.square_m, spec.marker_m, d)
    b.setLegacyPattern(spec.legacy_pattern)
    return b


def board_size_m(spec: BoardSpec) -> tuple[float, float]:
    return spec.squares_x * spec.square_m, spec.squares_y * spec.square_m


def board_corners(spec: BoardSpec) -> np.ndarray:
    """(N, 3) inner-corner positions in the board frame (m), indexed by ChArUco corner id."""
    return np.asarray(make_board(spec).getChessboardCorners(), dtype=np.float64)


def board_image(spec: BoardSpec, px_per_m: float, margin_px: int = 0) -> np.ndarray:
    """The board as a grey image, ``px_per_m`` pixels per metre (print at that scale), white margin around it."""
    w, h = board_size_m(spec)
    size = (round(w * px_per_m) + 2 * margin_px, round(h * px_per_m) + 2 * margin_px)
    return make_board(spec).generateImage(size, marginSize=margin_px, borderBits=1)


@dataclass(frozen=True)
class Detection:
    """ChArUco corners found in one image: ids (N,) into ``board_corners`` and pixel positions (N, 2)."""

    ids: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def object_points(self, spec: BoardSpec) -> np.ndarray:
        return board_corners(spec)[self.ids]


class BoardDetector:
    """``cv2.aruco.CharucoDetector`` with sub-pixel corner refinement."""

    def __init__(self, spec: BoardSpec, min_corners: int = 6) -> None:
        self.spec = spec
        self.min_corners = min_corners
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._det = cv2.aruco.CharucoDetector(make_board(spec), cv2.aruco.CharucoParameters(), params)

    def detect(self, image: np.ndarray) -> Detection | None:
        """Corners in ``image`` (grey or RGB uint8), or None when fewer than ``min_corners`` were found."""
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        corners, ids, _, _ = self._det.detectBoard(gray)
        if ids is None or len(ids) < self.min_corners:
            return None
        return Detection(ids.reshape(-1).astype(np.int64), corners.reshape(-1, 2).astype(np.float64))

"""The printed calibration target: a ChArUco board (OpenCV ``cv2.aruco``), its image for
printing (or texturing the twin), and its detection and pose in one RGB frame.

Board frame (OpenCV's): origin at the board's outer top-left corner, x along the rows of
squares, y along the columns, z = x cross y, pointing *into* the board (away from a camera that
faces it). Every board point has z = 0, so a board lying on the table puts the table plane at
the board origin's height (minus the board's thickness).

    spec = BoardSpec()                                     # 7 x 5 squares, 40 mm, 5x5 markers
    cv2.imwrite("board.png", spec.image(px_per_m=4000))    # print at 100 %
    obs = detect_board(frame.rgb, frame.intrinsics, spec)  # BoardObservation | None
    obs.T_camera_board                                     # (4, 4)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics
from teleograsp.core.transforms import make_T

MIN_CORNERS = 6  # inner corners needed for a pose (solvePnP needs >= 4 non-collinear)


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board.

    Attributes:
        squares_x, squares_y: chessboard squares along x and y.
        square: side of one square (m, as printed: measure it).
        marker: side of the ArUco marker inside a white square (m).
        dictionary: an OpenCV predefined dictionary name (``cv2.aruco.DICT_...``).
    """

    squares_x: int = 7
    squares_y: int = 5
    square: float = 0.04
    marker: float = 0.03
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise InvalidInputError(f"a ChArUco board needs at least 3 x 3 squares, got "
                                    f"{self.squares_x} x {self.squares_y}")
        if not (0 < self.marker < self.square):
            raise InvalidInputError(f"marker ({self.marker} m) must be positive and smaller "
                                    f"than the square ({self.square} m)")
        if not hasattr(cv2.aruco, self.dictionary):
            raise InvalidInputError(f"unknown ArUco dictionary {self.dictionary!r}")

    @property
    def size(self) -> tuple[float, float]:
        """Board extent (x, y) in metres."""
        return self.squares_x * self.square, self.squares_y * self.square

    def board(self) -> cv2.aruco.CharucoBoard:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square,
                                      self.marker, d)

    def image(self, px_per_m: float = 4000.0) -> NDArray[np.uint8]:
        """(H, W) uint8 image of the board, no margin: pixel (0, 0) is the board origin, image
        columns run along board x, rows along board y."""
        sx, sy = self.size
        w, h = round(sx * px_per_m), round(sy * px_per_m)
        img = self.board().generateImage((w, h), marginSize=0, borderBits=1)
        return np.asarray(img, dtype=np.uint8)

    def to_dict(self) -> dict[str, float | int | str]:
        return {"squares_x": self.squares_x, "squares_y": self.squares_y,
                "square": self.square, "marker": self.marker, "dictionary": self.dictionary}


@dataclass(frozen=True)
class BoardObservation:
    """The board seen in one image.

    Attributes:
        T_camera_board: (4, 4) board pose in the camera (OpenCV optical) frame.
        corners_uv: (K, 2) detected inner-corner pixels.
        corners_board: (K, 3) the same corners in the board frame (m, z = 0).
        reprojection_rms: RMS pixel error of the corners under the solved pose.
    """

    T_camera_board: NDArray[np.float64]
    corners_uv: NDArray[np.float64]
    corners_board: NDArray[np.float64]
    reprojection_rms: float

    @property
    def num_corners(self) -> int:
        return len(self.corners_uv)


def detect_board(rgb: NDArray[np.uint8], intrinsics: CameraIntrinsics, spec: BoardSpec,
                 dist: NDArray | None = None) -> BoardObservation | None:
    """Find the board in ``rgb`` (H, W, 3) and solve its pose; None when fewer than
    :data:`MIN_CORNERS` inner corners are found.

    Args:
        rgb: colour image (H, W, 3) uint8, RGB order.
        intrinsics: the camera's pinhole intrinsics (at the image's size).
        spec: the board.
        dist: OpenCV distortion coefficients (default none).
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InvalidInputError(f"rgb must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    if img.shape[:2] != (intrinsics.height, intrinsics.width):
        raise InvalidInputError(f"image {img.shape[1]}x{img.shape[0]} does not match the "
                                f"intrinsics {intrinsics.width}x{intrinsics.height}")
    board = spec.board()
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, _ = detector.detectBoard(gray)
    if corners is None or ids is None or len(ids) < MIN_CORNERS:
        return None
    corners = cv2.cornerSubPix(gray, np.ascontiguousarray(corners, np.float32), (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4))
    # OpenCV's stubs type a single (N, 1, 2) corner array as a sequence; it takes one array.
    obj, imgp = board.matchImagePoints(corners, ids)  # type: ignore[call-overload, arg-type]
    obj = np.asarray(obj, np.float64).reshape(-1, 3)
    imgp = np.asarray(imgp, np.float64).reshape(-1, 2)
    K = intrinsics.K
    D = np.zeros(5) if dist is None else np.asarray(dist, np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, imgp, K, D, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, imgp, K, D, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - imgp) ** 2, axis=1))))
    R, _ = cv2.Rodrigues(rvec)
    return BoardObservation(make_T(R, tvec.reshape(3)), imgp, obj, rms)

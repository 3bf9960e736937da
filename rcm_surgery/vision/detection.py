"""ArUco grid-board detection and pose (cv2.aruco, subpixel corners, solvePnP), ROS-free.

``BoardDetector.detect`` returns the board pose in the camera's optical frame (T_camera_board)
with what the gate needs: number of markers, reprojection error (RMS over the corners, px).
``gate`` says why an estimate is not usable. ``BoardTracker`` turns a stream of estimates into
a stable board pose: N consecutive consistent estimates, republished only when the board moved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from rcm_surgery.scenario.board import BoardSpec
from rcm_surgery.vision.calibration import transform_difference


@dataclass
class Detection:
    """One image's result. ``camera_board`` is None when no pose could be computed."""

    markers: int  # markers detected (belonging to the board) and used for the pose
    camera_board: np.ndarray | None  # T_camera_board (4x4)
    reprojection_rms: float  # px, over all matched corners; inf without pose
    reprojection_max: float  # px
    ids: np.ndarray  # detected marker ids
    image_points: np.ndarray | None = None  # (n, 2) matched corners
    detect_time: float = 0.0  # s
    pose_time: float = 0.0  # s
    rejected: int = 0  # markers detected but dropped as outliers (displaced corners)


@dataclass(frozen=True)
class Gate:
    """Acceptance of an estimate: enough markers and a small reprojection error."""

    min_markers: int = 6
    max_reprojection_error: float = 1.0  # px RMS

    def reason(self, detection: Detection) -> str | None:
        """Why ``detection`` must not be used (a short, user-facing reason), or None."""
        if detection.markers == 0:
            return "no markers"
        if detection.markers < self.min_markers:
            return f"too few markers: {detection.markers} < {self.min_markers}"
        if detection.camera_board is None:
            return "pose estimation failed"
        if not detection.reprojection_rms <= self.max_reprojection_error:
            return (
                f"reprojection error above gate: {detection.reprojection_rms:.3f} px > "
                f"{self.max_reprojection_error:.3f} px"
            )
        return None


class BoardDetector:
    """cv2.aruco.ArucoDetector with CORNER_REFINE_SUBPIX, matchImagePoints and solvePnP.

    The subpixel window is 3 px (7x7): the board's 6 mm gaps are only 4-7 px wide in the
    720p image, a larger window reaches the neighbouring marker and biases the corners
    (measured: 1.2 mm board position error with OpenCV's default, 0.16 mm with 3 px).
    """

    def __init__(
        self,
        board: BoardSpec,
        camera_matrix: np.ndarray,
        distortion: np.ndarray | None = None,
        outlier_factor: float = 3.0,
        outlier_floor: float = 0.5,
        outlier_passes: int = 2,
    ) -> None:
        self.board = board
        self.outlier_factor = outlier_factor  # x the median corner error ...
        self.outlier_floor = outlier_floor  # ... but at least this many px: a marker's worst corner beyond is dropped
        self.outlier_passes = outlier_passes
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
        parameters = cv2.aruco.DetectorParameters()
        parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # Window = min(3 px, 1 module): the 6 mm gaps between markers are only 4-7 px wide.
        parameters.cornerRefinementWinSize = 3
        parameters.relativeCornerRefinmentWinSize = 1.0
        parameters.cornerRefinementMaxIterations = 50
        parameters.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(dictionary, parameters)
        self.grid = cv2.aruco.GridBoard(board.markers, board.marker_length, board.marker_separation, dictionary)
        self.set_camera(camera_matrix, distortion)

    def set_camera(self, camera_matrix: np.ndarray, distortion: np.ndarray | None = None) -> None:
        self.camera_matrix = np.asarray(camera_matrix, dtype=float).reshape(3, 3)
        self.distortion = np.zeros(5) if distortion is None else np.asarray(distortion, dtype=float).ravel()

    def detect(self, image: np.ndarray) -> Detection:
        """Detect the board in an RGB (or grey) image and estimate T_camera_board."""
        start = time.perf_counter()
        gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
        corners, ids, _ = self.detector.detectMarkers(gray)
        detected = time.perf_counter()
        if ids is None or len(ids) == 0:
            return Detection(0, None, float("inf"), float("inf"), np.zeros(0, int), detect_time=detected - start)
        ids = ids.ravel()
        valid = ids < self.board.count
        corners = [c for c, ok in zip(corners, valid, strict=True) if ok]
        ids = ids[valid]
        result = Detection(len(ids), None, float("inf"), float("inf"), ids, detect_time=detected - start)
        if len(ids) == 0:
            return result
        objects, points = self.grid.matchImagePoints(corners, ids.reshape(-1, 1))
        if objects is None or len(objects) < 4:
            result.pose_time = time.perf_counter() - detected
            return result
        objects = objects.reshape(-1, 3).astype(np.float64)
        points = points.reshape(-1, 2).astype(np.float64)
        keep = np.ones(len(objects) // 4, dtype=bool)
        pose = self._solve(objects, points)
        for _ in range(self.outlier_passes):
            if pose is None:
                break
            errors = self._reprojection(objects, points, *pose)
            # A partly occluded or blurred marker is detected with displaced corners: drop markers
            # whose worst corner is far off the consensus of the others, then solve again.
            worst = errors.reshape(-1, 4).max(axis=1)
            threshold = max(self.outlier_factor * float(np.median(errors[np.repeat(keep, 4)])), self.outlier_floor)
            new_keep = keep & (worst <= threshold)
            if new_keep.sum() < 2 or np.array_equal(new_keep, keep):
                break
            keep = new_keep
            corners_kept = np.repeat(keep, 4)
            pose = self._solve(objects[corners_kept], points[corners_kept], pose)
        result.pose_time = time.perf_counter() - detected
        if pose is None:
            return result
        rvec, tvec = pose
        corners_kept = np.repeat(keep, 4)
        errors = self._reprojection(objects, points, rvec, tvec)[corners_kept]
        transform = np.eye(4)
        transform[:3, :3] = cv2.Rodrigues(rvec)[0]
        transform[:3, 3] = tvec.ravel()
        if transform[2, 3] <= 0.0:  # the board behind the camera: a wrong PnP branch
            return result
        result.markers = int(keep.sum())
        result.rejected = int((~keep).sum())
        result.camera_board = transform
        result.reprojection_rms = float(np.sqrt(np.mean(errors**2)))
        result.reprojection_max = float(errors.max())
        result.image_points = points[corners_kept]
        return result

    def _solve(self, objects: np.ndarray, points: np.ndarray, guess=None):
        """(rvec, tvec) by IPPE (planar) refined with Levenberg-Marquardt, or None."""
        if len(objects) < 4:
            return None
        if guess is None:
            ok, rvec, tvec = cv2.solvePnP(objects, points, self.camera_matrix, self.distortion, flags=cv2.SOLVEPNP_IPPE)
            if not ok:
                return None
        else:
            rvec, tvec = guess[0].copy(), guess[1].copy()
        rvec, tvec = cv2.solvePnPRefineLM(objects, points, self.camera_matrix, self.distortion, rvec, tvec)
        if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            return None
        return rvec, tvec

    def _reprojection(self, objects: np.ndarray, points: np.ndarray, rvec, tvec) -> np.ndarray:
        projected, _ = cv2.projectPoints(objects, rvec, tvec, self.camera_matrix, self.distortion)
        return np.linalg.norm(projected.reshape(-1, 2) - points, axis=1)


def average_transforms(transforms: list[np.ndarray]) -> np.ndarray:
    """Mean of nearby rigid transforms: mean translation, rotation projected back onto SO(3)."""
    stack = np.asarray(transforms, dtype=float)
    mean = np.eye(4)
    mean[:3, 3] = stack[:, :3, 3].mean(axis=0)
    u, _, vt = np.linalg.svd(stack[:, :3, :3].mean(axis=0))
    rotation = u @ vt
    if np.linalg.det(rotation) < 0.0:
        u[:, -1] *= -1.0
        rotation = u @ vt
    mean[:3, :3] = rotation
    return mean


class BoardTracker:
    """Stable board pose from a stream of accepted estimates.

    ``update`` returns the pose to (re)publish, or None: after ``stable_count`` consecutive
    estimates within (``consistency_distance``, ``consistency_angle``) of each other, their
    mean is the stable pose; it is reported the first time and whenever it differs from the
    last reported one by more than (``move_distance``, ``move_angle``). ``reset`` forgets
    the consecutive run (a rejected or missing estimate breaks it).
    """

    def __init__(
        self,
        stable_count: int = 5,
        consistency_distance: float = 0.001,
        consistency_angle: float = 0.0035,
        move_distance: float = 0.002,
        move_angle: float = 0.0087,
    ) -> None:
        self.stable_count = stable_count
        self.consistency_distance = consistency_distance
        self.consistency_angle = consistency_angle
        self.move_distance = move_distance
        self.move_angle = move_angle
        self.run: list[np.ndarray] = []
        self.reported: np.ndarray | None = None

    @property
    def stable(self) -> np.ndarray | None:
        """The last reported stable pose."""
        return self.reported

    @property
    def run_length(self) -> int:
        """Consecutive consistent estimates so far (capped at ``stable_count``)."""
        return len(self.run)

    def reset(self) -> None:
        self.run = []

    def update(self, pose: np.ndarray) -> np.ndarray | None:
        for previous in self.run[:1] + self.run[-1:]:  # consistent with the oldest and the newest of the run
            distance, angle = transform_difference(previous, pose)
            if distance > self.consistency_distance or angle > self.consistency_angle:
                self.run = []
                break
        self.run.append(np.array(pose, dtype=float))
        self.run = self.run[-self.stable_count :]
        if len(self.run) < self.stable_count:
            return None
        mean = average_transforms(self.run)
        if self.reported is not None:
            distance, angle = transform_difference(self.reported, mean)
            if distance <= self.move_distance and angle <= self.move_angle:
                return None
        self.reported = mean
        return mean

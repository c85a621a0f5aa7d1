"""Rigid transforms: a small immutable SE(3) type used across the robot abstraction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Vector = npt.NDArray[np.float64]


def _skew(v: Vector) -> Vector:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rotation_about(axis: Vector | list[float], angle: float) -> Vector:
    """Rotation matrix for `angle` [rad] about unit `axis` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = _skew(a)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotation_log(rotation: Vector) -> Vector:
    """Axis-angle vector [rad] of a rotation matrix (inverse of the exponential map)."""
    cos = (np.trace(rotation) - 1.0) / 2.0
    cos = min(1.0, max(-1.0, cos))
    angle = float(np.arccos(cos))
    if angle < 1e-9:
        return np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0],
                         rotation[1, 0] - rotation[0, 1]]) / 2.0
    if np.pi - angle < 1e-6:
        # Near pi: axis from the symmetric part.
        m = (rotation + np.eye(3)) / 2.0
        axis = np.sqrt(np.clip(np.diag(m), 0.0, None))
        i = int(np.argmax(axis))
        axis = m[i] / axis[i]
        return axis / np.linalg.norm(axis) * angle
    w = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0],
                  rotation[1, 0] - rotation[0, 1]])
    return w * angle / (2.0 * np.sin(angle))


@dataclass(frozen=True)
class Pose:
    """A rigid transform `T_a_b`: maps coordinates in frame b to frame a.

    Attributes:
        rotation: 3x3 rotation matrix.
        translation: Position of b's origin in a [m].
    """

    rotation: Vector
    translation: Vector

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=float).reshape(3, 3)
        t = np.array(self.translation, dtype=float).reshape(3)
        r.flags.writeable = False
        t.flags.writeable = False
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation", t)

    @staticmethod
    def identity() -> Pose:
        return Pose(np.eye(3), np.zeros(3))

    @staticmethod
    def from_matrix(matrix: Vector) -> Pose:
        m = np.asarray(matrix, dtype=float)
        return Pose(m[:3, :3], m[:3, 3])

    @staticmethod
    def from_translation(xyz: Vector | list[float]) -> Pose:
        return Pose(np.eye(3), np.asarray(xyz, dtype=float))

    def matrix(self) -> Vector:
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def __matmul__(self, other: Pose) -> Pose:
        return Pose(self.rotation @ other.rotation,
                    self.rotation @ other.translation + self.translation)

    def inverse(self) -> Pose:
        rt = self.rotation.T
        return Pose(rt, -rt @ self.translation)

    def apply(self, point: Vector) -> Vector:
        """Map a point (or Nx3 points) from frame b into frame a."""
        p = np.asarray(point, dtype=float)
        return p @ self.rotation.T + self.translation

    def translated_local(self, offset: Vector | list[float]) -> Pose:
        """This pose moved by `offset` expressed in its own (b) frame."""
        return Pose(self.rotation, self.translation + self.rotation @ np.asarray(offset, float))

    def rotated_local(self, axis: Vector | list[float], angle: float) -> Pose:
        """This pose rotated by `angle` [rad] about `axis` expressed in its own frame."""
        return Pose(self.rotation @ rotation_about(axis, angle), self.translation)

    def error_to(self, target: Pose) -> tuple[float, float]:
        """Distance [m] and rotation angle [rad] from this pose to `target`."""
        dp = float(np.linalg.norm(target.translation - self.translation))
        dr = float(np.linalg.norm(rotation_log(self.rotation.T @ target.rotation)))
        return dp, dr

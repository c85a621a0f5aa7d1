"""The switch's port panel as data: numbering, pitch, opening size and the port frame.

The ARISTA 7050QX-32S front panel: 2 rows x 16 columns of QSFP cages. Ports are numbered
as on the switch: port 1 top-left, odd ports in the top row (row 0), even ports in the
bottom row (row 1); column 0 is the left-most as seen from the robots.

Frames:
    switch frame: origin at the centre of the port face; +x into the switch (away from the
        robots), +y to the left as seen from the robots, +z up. Placed in the world by
        translation only; world axes are the same.
    port frame: origin at the centre of the cage opening; +z into the switch (insertion
        direction), +x to the right as seen from the robots, +y down (right-handed; it
        matches the camera/image convention).

The sim builds its switch from these numbers (`bt_cable.sim.scene.switch`); the hardware
configuration derives the target's pose from them when it is not measured.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from bt_cable.robots.pose import Pose
from bt_cable.task.errors import TaskError

Array = npt.NDArray[np.float64]

N_ROWS = 2
"""Port rows (stacked cages)."""
N_COLS = 16
"""Port columns."""
N_PORTS = N_ROWS * N_COLS
"""QSFP ports on the panel."""

PORT_PITCH_X = 0.0215
"""Horizontal port pitch, centre to centre [m] (plausible for ganged cages, not read from
a datasheet)."""
PORT_PITCH_Y = 0.0130
"""Vertical pitch between the two rows, centre to centre [m]."""
PORT_WIDTH = 0.01875
"""Cage opening width (port x) [m] (SFF-8436 cage aperture class)."""
PORT_HEIGHT = 0.0086
"""Cage opening height (port y) [m]."""
PORT_DEPTH = 0.0524
"""Depth of the recess from the face to the end stop [m] (a seated module's inside length)."""
LEAD_IN = 0.0008
"""Size of the 45-degree lead-in chamfer at the cage mouth, on every wall [m]."""

R_SWITCH_PORT: Array = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Rotation of the port frame in the switch frame (columns: port x, y, z)."""


def port_number(row: int, col: int) -> int:
    """Switch port number of a (row, col) position (odd on top, even below).

    Raises:
        TaskError: A row or column outside the panel.
    """
    if not (0 <= row < N_ROWS and 0 <= col < N_COLS):
        raise TaskError(
            f"port position must have row in 0..{N_ROWS - 1} and col in 0..{N_COLS - 1}, "
            f"got row={row}, col={col}")
    return 2 * col + row + 1


def port_position(number: int) -> tuple[int, int]:
    """(row, col) of a switch port number 1..32.

    Raises:
        TaskError: Not an integer port number on the panel.
    """
    if not isinstance(number, int | np.integer) or not 1 <= int(number) <= N_PORTS:
        raise TaskError(f"port number must be an integer in 1..{N_PORTS}, got {number!r}")
    n = int(number) - 1
    return n % 2, n // 2


def port_center_switch(row: int, col: int) -> Array:
    """Centre of the opening of the port at (row, col) in the switch frame [m]."""
    return np.array([0.0, (0.5 * (N_COLS - 1) - col) * PORT_PITCH_X,
                     (0.5 * (N_ROWS - 1) - row) * PORT_PITCH_Y])


def port_pose_world(face_center_world: Array | tuple[float, float, float],
                    number: int) -> Pose:
    """T_world_port of port `number` on a switch whose face centre is at `face_center_world`.

    Args:
        face_center_world: Centre of the switch's port face in the world frame [m].
        number: Switch port number, 1..32.

    Raises:
        TaskError: Not a port number on the panel.
    """
    row, col = port_position(number)
    c = np.asarray(face_center_world, dtype=float).reshape(3)
    return Pose(R_SWITCH_PORT, c + port_center_switch(row, col))

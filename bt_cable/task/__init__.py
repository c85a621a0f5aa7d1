"""The task's vocabulary, shared by the core, the sim, the hardware and the evaluation."""

from bt_cable.task.conditions import (
    ENV_CLASSES,
    PORT_STATES,
    EnvClass,
    check_env_class,
    check_port_state,
)
from bt_cable.task.errors import TaskError
from bt_cable.task.ports import (
    LEAD_IN,
    N_COLS,
    N_PORTS,
    N_ROWS,
    PORT_DEPTH,
    PORT_HEIGHT,
    PORT_PITCH_X,
    PORT_PITCH_Y,
    PORT_WIDTH,
    R_SWITCH_PORT,
    port_center_switch,
    port_number,
    port_pose_world,
    port_position,
)

__all__ = [
    "ENV_CLASSES",
    "LEAD_IN",
    "N_COLS",
    "N_PORTS",
    "N_ROWS",
    "PORT_DEPTH",
    "PORT_HEIGHT",
    "PORT_PITCH_X",
    "PORT_PITCH_Y",
    "PORT_STATES",
    "PORT_WIDTH",
    "R_SWITCH_PORT",
    "EnvClass",
    "TaskError",
    "check_env_class",
    "check_port_state",
    "port_center_switch",
    "port_number",
    "port_pose_world",
    "port_position",
]

"""RTDE wire format (protocol version 2): package framing, variable types, recipe packing."""

from __future__ import annotations

import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

# Package types (the ASCII letter of each).
REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")
CONTROL_PACKAGE_SETUP_INPUTS = ord("I")
CONTROL_PACKAGE_START = ord("S")
CONTROL_PACKAGE_PAUSE = ord("P")

HEADER = struct.Struct(">HB")
"""Package header: total size including the header (uint16), package type (uint8)."""

#: struct format (big-endian, no header) and number of values of each RTDE type.
TYPE_FORMATS: dict[str, tuple[str, int]] = {
    "BOOL": ("?", 1),
    "UINT8": ("B", 1),
    "UINT32": ("I", 1),
    "UINT64": ("Q", 1),
    "INT32": ("i", 1),
    "DOUBLE": ("d", 1),
    "VECTOR3D": ("ddd", 3),
    "VECTOR6D": ("dddddd", 6),
    "VECTOR6INT32": ("iiiiii", 6),
    "VECTOR6UINT32": ("IIIIII", 6),
}

# Controller outputs the emulator can report, with their RTDE types (the RTDE guide's
# names). Anything else is answered NOT_FOUND, as the controller does.
_OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D", "target_qd": "VECTOR6D", "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D", "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D", "actual_qd": "VECTOR6D", "actual_current": "VECTOR6D",
    "actual_current_window": "VECTOR6D",
    "joint_control_output": "VECTOR6D", "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D", "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D", "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64", "actual_digital_output_bits": "UINT64",
    "joint_temperatures": "VECTOR6D", "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32", "joint_mode": "VECTOR6INT32", "safety_mode": "INT32",
    "safety_status": "INT32", "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE", "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE", "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE", "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D", "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D", "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32", "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32", "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE", "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE", "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32", "euromap67_output_bits": "UINT32",
    "tool_mode": "UINT32", "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE", "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32", "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE", "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32", "output_bit_registers32_to_63": "UINT32",
    "payload": "DOUBLE", "payload_cog": "VECTOR3D", "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32", "ft_raw_wrench": "VECTOR6D",
    "tool_output_mode": "UINT8", "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
}

#: Controller inputs the emulator accepts (besides the registers), with their types.
_INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32", "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8", "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8", "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8", "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8", "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE", "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32", "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
}

NUM_REGISTERS = 48
"""General purpose int and double registers per direction (0..47)."""


def output_type(name: str) -> str:
    """RTDE type of a controller output variable, or "NOT_FOUND"."""
    if name in _OUTPUT_TYPES:
        return _OUTPUT_TYPES[name]
    for prefix, kind in (("output_int_register_", "INT32"),
                         ("output_double_register_", "DOUBLE"),
                         ("input_int_register_", "INT32"),
                         ("input_double_register_", "DOUBLE")):
        if name.startswith(prefix) and _register_index(name, prefix) is not None:
            return kind
    if name.startswith("output_bit_register_") or name.startswith("input_bit_register_"):
        return "BOOL"
    return "NOT_FOUND"


def input_type(name: str) -> str:
    """RTDE type of a controller input variable, or "NOT_FOUND"."""
    if name in _INPUT_TYPES:
        return _INPUT_TYPES[name]
    for prefix, kind in (("input_int_register_", "INT32"),
                         ("input_double_register_", "DOUBLE")):
        if name.startswith(prefix) and _register_index(name, prefix) is not None:
            return kind
    if name.startswith("input_bit_register_"):
        return "BOOL"
    return "NOT_FOUND"


def _register_index(name: str, prefix: str) -> int | None:
    tail = name[len(prefix):]
    if not tail.isdigit():
        return None
    index = int(tail)
    return index if 0 <= index < NUM_REGISTERS else None


@dataclass(frozen=True)
class Recipe:
    """One output or input recipe: its id, variable names and types.

    Attributes:
        recipe_id: Id the controller assigned (1..255).
        names: Variable names in package order.
        types: RTDE type of each.
        fmt: struct of a package body after the recipe id byte.
    """

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    fmt: struct.Struct

    @staticmethod
    def build(recipe_id: int, names: tuple[str, ...], types: tuple[str, ...]) -> Recipe:
        fmt = ">" + "".join(TYPE_FORMATS[t][0] for t in types if t in TYPE_FORMATS)
        return Recipe(recipe_id, names, types, struct.Struct(fmt))

    @property
    def valid(self) -> bool:
        """False when a variable was NOT_FOUND or IN_USE."""
        return all(t in TYPE_FORMATS for t in self.types)

    def pack(self, values: dict[str, object]) -> bytes:
        """A DATA_PACKAGE body (recipe id + values) from a name -> value mapping."""
        flat: list[object] = []
        for name, kind in zip(self.names, self.types, strict=True):
            v = values[name]
            if TYPE_FORMATS[kind][1] == 1:
                flat.append(v)
            else:
                flat.extend(cast(Sequence[object], v))
        return bytes([self.recipe_id]) + self.fmt.pack(*flat)

    def unpack(self, body: bytes) -> dict[str, object]:
        """Values of a DATA_PACKAGE body (after the recipe id byte), by name."""
        flat = self.fmt.unpack(body)
        out: dict[str, object] = {}
        i = 0
        for name, kind in zip(self.names, self.types, strict=True):
            n = TYPE_FORMATS[kind][1]
            out[name] = flat[i] if n == 1 else tuple(flat[i:i + n])
            i += n
        return out


def frame(kind: int, payload: bytes = b"") -> bytes:
    """One package: header + payload."""
    return HEADER.pack(HEADER.size + len(payload), kind) + payload


def read_exactly(sock: socket.socket, n: int) -> bytes:
    """Read n bytes, or raise ConnectionError when the peer closed the connection."""
    chunks = bytearray()
    while len(chunks) < n:
        chunk = sock.recv(n - len(chunks))
        if not chunk:
            raise ConnectionError("peer closed the connection")
        chunks.extend(chunk)
    return bytes(chunks)


def read_package(sock: socket.socket) -> tuple[int, bytes]:
    """Read one package; returns its type and payload."""
    size, kind = HEADER.unpack(read_exactly(sock, HEADER.size))
    if size < HEADER.size:
        raise ConnectionError(f"malformed RTDE header: size {size}")
    return kind, read_exactly(sock, size - HEADER.size)

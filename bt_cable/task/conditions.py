"""The conditions a trial runs under: target port states and cable environment classes."""

from __future__ import annotations

from enum import Enum

from bt_cable.task.errors import TaskError

PORT_STATES = ("empty", "occupied")
"""Target port states (paper IV-C): no transceiver seated, or one to be replaced."""


class EnvClass(Enum):
    """Cable environment classes of paper VI-B (how the cables around the port are laid)."""

    STRUCTURED = "structured"
    SEMI_CHAOTIC = "semi_chaotic"
    CHAOTIC = "chaotic"

    @property
    def flag(self) -> str:
        """The spelling on command lines and in sweep files ("semi-chaotic")."""
        return self.value.replace("_", "-")

    @staticmethod
    def parse(value: EnvClass | str) -> EnvClass:
        """An EnvClass from itself or its name ("structured", "semi_chaotic", "chaotic").

        Raises:
            TaskError: Any other value (the message lists the names).
        """
        if isinstance(value, EnvClass):
            return value
        for e in EnvClass:
            if value == e.value:
                return e
        raise TaskError(
            f"env_class must be one of {[e.value for e in EnvClass]}, got {value!r}")


ENV_CLASSES = tuple(e.flag for e in EnvClass)
"""Environment class names as written on command lines: structured, semi-chaotic, chaotic."""


def check_port_state(value: str | None) -> None:
    """Refuse a requested port state outside PORT_STATES (None: the backend's default).

    Raises:
        TaskError: Naming the valid states.
    """
    if value is not None and value not in PORT_STATES:
        raise TaskError(f"port_state must be one of {', '.join(PORT_STATES)}; got {value!r}")


def check_env_class(value: str | None) -> None:
    """Refuse a requested environment class outside ENV_CLASSES (None: the default).

    Raises:
        TaskError: Naming the valid classes, as spelt on command lines.
    """
    if value is not None and value not in ENV_CLASSES:
        raise TaskError(f"env_class must be one of {', '.join(ENV_CLASSES)}; got {value!r}")

"""The error a value outside the task vocabulary raises."""

from __future__ import annotations

from bt_cable.errors import ConfigurationError


class TaskError(ConfigurationError):
    """A port state, environment class or port number outside the task's vocabulary."""

"""Errors raised while configuring, generating or building a simulation scene."""

from __future__ import annotations

from bt_cable.errors import BtCableError, ConfigurationError


class SceneConfigError(ConfigurationError):
    """A scene configuration value is invalid (names the field and what was expected)."""


class SceneBuildError(BtCableError):
    """A generated scene did not compile in MuJoCo, or its physics diverged."""

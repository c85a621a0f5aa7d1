"""Fixtures of the robot tests (defined in robot_fixtures.py)."""

from robot_fixtures import mj_model, pin_model  # noqa: F401

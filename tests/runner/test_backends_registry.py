"""Backend selection by name: lazy import, clear errors, validated options."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from run_doubles import NoopCell

from bt_cable.backends import (
    BACKENDS,
    BackendOptions,
    backend_names,
    check_backend_options,
    create_backend,
    resolve_backend,
)
from bt_cable.errors import BackendError, ConfigurationError

TABLE = {
    "fake": "run_doubles:create_backend",
    "broken": "run_doubles:create_broken_backend",
    "gone": "bt_cable.no_such_backend:create_backend",
    "noattr": "run_doubles:no_such_factory",
    "notacell": "builtins:repr",
}


def test_registry_names_the_real_backends() -> None:
    assert BACKENDS["sim"] == "bt_cable.sim.backend:create_backend"
    assert BACKENDS["hardware"] == "bt_cable.robots.hardware.backend:create_backend"
    assert backend_names() == ["hardware", "sim"]


def test_unknown_backend_lists_known_ones() -> None:
    with pytest.raises(BackendError,
                       match=r"unknown backend 'moon'; known backends: hardware, sim"):
        resolve_backend("moon")


def test_missing_module_is_a_backend_error() -> None:
    with pytest.raises(BackendError, match=r"backend 'gone' is not available: module "
                                           r"'bt_cable.no_such_backend' could not be imported"):
        resolve_backend("gone", TABLE)


def test_missing_factory_is_a_backend_error() -> None:
    with pytest.raises(BackendError, match="has no callable 'no_such_factory'"):
        resolve_backend("noattr", TABLE)


def test_create_backend_passes_options_and_checks_result() -> None:
    cell = create_backend("fake", BackendOptions(seed=3), TABLE)
    assert isinstance(cell, NoopCell)
    with pytest.raises(BackendError,
                       match=r"backend 'broken' failed to start: OSError: no display"):
        create_backend("broken", BackendOptions(), TABLE)
    with pytest.raises(BackendError, match=r"returned str, expected a robots\.interface\.Cell"):
        create_backend("notacell", BackendOptions(), TABLE)


def test_the_core_validates_only_what_it_reads() -> None:
    with pytest.raises(ConfigurationError, match="rate_hz must be positive"):
        BackendOptions(rate_hz=0.0)
    # The scene request passes through the core unchanged; its backend judges it.
    options = BackendOptions(port_state="full", env_class="messy", cables=0)
    assert (options.port_state, options.env_class, options.cables) == ("full", "messy", 0)


@pytest.mark.parametrize("backend, kwargs, message", [
    ("sim", {"port_state": "full"}, "port_state must be one of empty, occupied; got 'full'"),
    ("sim", {"env_class": "messy"},
     "env_class must be one of structured, semi-chaotic, chaotic; got 'messy'"),
    ("sim", {"cables": 0}, "cables must be at least 1; got 0"),
    ("sim", {"segments": 0}, "segments must be at least 1; got 0"),
    ("hardware", {"port_state": "full"}, "port_state must be one of empty, occupied"),
])
def test_backends_validate_their_scene_options(backend: str, kwargs: dict[str, object],
                                               message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        check_backend_options(backend, BackendOptions(**kwargs))  # type: ignore[arg-type]


def test_backend_checks_its_options_without_building() -> None:
    from bt_cable.sim.scene.errors import SceneConfigError

    check_backend_options("sim", BackendOptions(scene="small", cables=8))
    with pytest.raises(SceneConfigError, match=r"unknown scene preset 'huge' \(presets: "
                                               r"small, default\)"):
        check_backend_options("sim", BackendOptions(scene="huge"))
    with pytest.raises(SceneConfigError, match=r"n_cables must be an integer in 1\.\.31 with "
                                               r"the target port empty, got 40"):
        check_backend_options("sim", BackendOptions(cables=40, port_state="empty"))
    with pytest.raises(BackendError, match="sim backend: unknown option"):
        check_backend_options("sim", BackendOptions(extra={"gravity": 0}))
    with pytest.raises(BackendError, match="needs a cell configuration"):
        check_backend_options("hardware", BackendOptions())
    check_backend_options("fake", BackendOptions(), TABLE)  # no check_options: accepted
    with pytest.raises(BackendError, match="unknown backend 'moon'"):
        check_backend_options("moon", BackendOptions())


def test_options_to_dict_is_json() -> None:
    options = BackendOptions(seed=2, scene="small", cables=8, segments=15, port_state="occupied",
                             env_class="chaotic", extra={"noise": 0.001})
    data = json.loads(json.dumps(options.to_dict()))
    assert data["cables"] == 8 and data["out_dir"] is None and data["extra"] == {"noise": 0.001}


def test_core_and_cli_do_not_import_a_backend() -> None:
    code = ("import sys, bt_cable.runner, bt_cable.cli.bt_run, bt_cable.backends; "
            "print(sorted(m for m in ('mujoco', 'rtde_control', 'rtde_receive') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == "[]"

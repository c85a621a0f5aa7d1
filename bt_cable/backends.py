"""Backend selection by name: the core creates a Cell without importing mujoco or ur_rtde."""

from __future__ import annotations

import importlib
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

from bt_cable.errors import BackendError, ConfigurationError
from bt_cable.robots.interface import Cell

log = logging.getLogger(__name__)

#: Backend name -> "module:function" of its factory, imported only when selected.
BACKENDS: dict[str, str] = {
    "sim": "bt_cable.sim.backend:create_backend",
    "hardware": "bt_cable.robots.hardware.backend:create_backend",
}



@dataclass(frozen=True)
class BackendOptions:
    """What a backend factory needs to build a cell.

    The core reads only `seed`, `rate_hz` and `out_dir`. The scene request (`scene`,
    `cables`, `segments`, `port_state`, `env_class`) and `extra` are passed to the backend
    as given: each backend validates what it uses in its `check_options` (see
    `check_backend_options`) and its factory, and says what it refuses.

    Attributes:
        seed: Seed of the backend's random generator (scene randomization, noise).
        scene: Name of a scene preset, or None for the backend's default.
        cables: Number of cables around the port, or None for the preset's.
        segments: Segments per cable, or None for the preset's.
        port_state: "empty", "occupied" (`bt_cable.task.PORT_STATES`), or None for the
            backend's default.
        env_class: Clutter class (`bt_cable.task.ENV_CLASSES`: "structured",
            "semi-chaotic", "chaotic"), or None.
        rate_hz: Rate at which the tree is ticked [Hz]; the backend may use it to pick
            its control step.
        out_dir: Run folder the backend may write into (renders, logs), or None.
        extra: Backend-specific options, passed through unchanged.
    """

    seed: int = 0
    scene: str | None = None
    cables: int | None = None
    segments: int | None = None
    port_state: str | None = None
    env_class: str | None = None
    rate_hz: float = 50.0
    out_dir: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ConfigurationError(f"rate_hz must be positive; got {self.rate_hz}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy (the out_dir as a string)."""
        data = asdict(self)
        data["out_dir"] = str(self.out_dir) if self.out_dir is not None else None
        return data


BackendFactory = Callable[[BackendOptions], Cell]


class SettledScene(Protocol):
    """A backend's scene, generated and settled once so that many trials start from it.

    Opaque to the core: it is made by `settle_scene` and handed back to
    `create_backend_from`; the evaluation reads only its settle time.
    """

    @property
    def settle_wall_time(self) -> float:
        """Wall time spent settling [s]."""


def backend_names() -> list[str]:
    """The known backend names, sorted."""
    return sorted(BACKENDS)


def resolve_backend(name: str, table: Mapping[str, str] | None = None) -> BackendFactory:
    """Import and return the factory registered under `name`.

    Args:
        name: A backend name ("sim", "hardware").
        table: Name -> "module:function" table; defaults to BACKENDS.

    Raises:
        BackendError: The name is unknown, or its module or factory cannot be imported
            (the message lists the known backends).
    """
    module, attr, known = _backend_module(name, table)
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise BackendError(
            f"backend {name!r}: {module.__name__!r} has no callable {attr!r}; known backends: "
            f"{known}"
        )
    log.debug("backend %r: %s:%s", name, module.__name__, attr)
    return _logged(name, factory)


def check_backend_options(name: str, options: BackendOptions,
                          table: Mapping[str, str] | None = None) -> None:
    """Validate `options` for backend `name` without creating anything.

    A backend module may define `check_options(options)`, which raises for options its
    factory would refuse (an unknown preset, too many cables) and is cheap: no physics,
    no connection. Callers run it before they make a run folder, so that bad input
    leaves nothing behind. Backends without one accept everything here and may still
    refuse in their factory.

    Raises:
        BackendError: Unknown or unavailable backend.
        ConfigurationError: The backend refuses the options (the message says which).
    """
    module, _, _ = _backend_module(name, table)
    check = getattr(module, "check_options", None)
    if callable(check):
        check(options)


def _logged(name: str, factory: BackendFactory) -> BackendFactory:
    """`factory`, logging how long the backend took to start (the sim: to settle)."""

    def create(options: BackendOptions) -> Cell:
        log.debug("starting backend %r: %s", name, options.to_dict())
        start = time.perf_counter()
        cell = factory(options)
        log.info("backend %r started in %.2f s wall: %s", name, time.perf_counter() - start,
                 type(cell).__name__)
        return cell

    return create


def settle_scene(name: str, options: BackendOptions,
                 table: Mapping[str, str] | None = None) -> SettledScene:
    """Generate and settle the scene of `options` once, for `create_backend_from`.

    A backend that can start many cells from one scene (the sim: common random numbers
    across policies) defines `settle_scene(options)` and `create_backend_from(settled)`.

    Raises:
        BackendError: Unknown backend, one that cannot settle a scene, or its failure.
    """
    settled: SettledScene = _backend_function(name, "settle_scene", table)(options)
    return settled


def create_backend_from(name: str, settled: SettledScene,
                        table: Mapping[str, str] | None = None) -> Cell:
    """A fresh cell of backend `name` starting from a scene of its `settle_scene`.

    Raises:
        BackendError: Unknown backend, one that cannot start from a settled scene, or its
            failure.
    """
    cell: Cell = _backend_function(name, "create_backend_from", table)(settled)
    return cell


def _backend_function(name: str, attr: str,
                      table: Mapping[str, str] | None) -> Callable[..., Any]:
    module, _, _ = _backend_module(name, table)
    function = getattr(module, attr, None)
    if not callable(function):
        raise BackendError(f"backend {name!r} has no {attr}: it cannot start trials from "
                           f"a settled scene")
    return function


def collision_geometry(name: str, table: Mapping[str, str] | None = None,
                       **layout: Any) -> Any:
    """The collision geometry (`bt_cable.robots.collision.CellGeometry`) that backend
    `name` builds for a cell laid out as `layout` (target_port, switch_face_center,
    chopstick_base, gripper_base): how the hardware backend gets the sim's shapes of its
    configured cell without importing the sim.

    Raises:
        BackendError: Unknown backend, or one without `collision_geometry`.
    """
    module, _, _ = _backend_module(name, table)
    function = getattr(module, "collision_geometry", None)
    if not callable(function):
        raise BackendError(f"backend {name!r} builds no collision geometry")
    return function(**layout)


def _backend_module(name: str, table: Mapping[str, str] | None) -> tuple[Any, str, str]:
    """The imported module of backend `name`, its factory's name and the known names."""
    table = BACKENDS if table is None else table
    known = ", ".join(sorted(table))
    if name not in table:
        raise BackendError(f"unknown backend {name!r}; known backends: {known}")
    module_name, _, attr = table[name].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise BackendError(
            f"backend {name!r} is not available: module {module_name!r} could not be "
            f"imported ({exc}); known backends: {known}"
        ) from exc
    return module, attr, known


def create_backend(name: str, options: BackendOptions,
                   table: Mapping[str, str] | None = None) -> Cell:
    """Create the cell of backend `name`; any failure becomes a BackendError.

    Raises:
        BackendError: Unknown or unavailable backend, or its factory failed.
    """
    factory = resolve_backend(name, table)
    try:
        cell = factory(options)
    except BackendError:
        raise
    except ConfigurationError:
        raise
    except Exception as exc:
        raise BackendError(f"backend {name!r} failed to start: {type(exc).__name__}: {exc}") \
            from exc
    if not isinstance(cell, Cell):
        raise BackendError(
            f"backend {name!r} returned {type(cell).__name__}, expected a robots.interface.Cell"
        )
    return cell

"""Randomized, spline-routed fibre cables as MuJoCo 4 flex rods (discrete elastic rods).

Each cable leaves the boot of its port's transceiver along the port axis, runs out to a
stand-off, then sideways to a zip-tie bundle at the side of the switch, sagging under its
slack in between (paper V-A: "Cable geometry is determined using a spline model"). The
route is a centripetal Catmull-Rom spline through those way-points, resampled at equal
arc length so the rod edges have (nearly) equal rest lengths. Both end edges are pinned (the
boot and the zip tie clamp the cable's direction); the rest shape is the routed shape.

Randomization (paper V-A), drawn per bundle: attachment height of the zip tie above the
bottom of the switch chassis in (0, 10) cm, bundle diameter in (1, 6) cm, slack (cable
length beyond the taut route) in (3, 10) cm. Environment classes (paper VI-B):

- structured: each row has its own bundle; cables keep their order (no crossings except
  a few swapped same-row neighbours).
- semi_chaotic: one bundle for all cables, ordered, a few same-row swaps.
- chaotic: one bundle, no organization: stand-offs, bundle slots and slack are shuffled
  across both rows, so cables cross and start interleaved.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt

from bt_cable.sim.scene.errors import SceneConfigError
from bt_cable.sim.scene.switch import CHASSIS_HEIGHT, Port, SwitchLayout
from bt_cable.sim.scene.xmlfmt import num, vec

Array = npt.NDArray[np.float64]

CABLE_CONTACT = 'contype="2" conaffinity="3"'
"""Cables collide with scenery, arms and tools (bit 1) and with each other (bit 2)."""


class EnvClass(Enum):
    """Cable environment classes of paper VI-B."""

    STRUCTURED = "structured"
    SEMI_CHAOTIC = "semi_chaotic"
    CHAOTIC = "chaotic"

    @staticmethod
    def parse(value: EnvClass | str) -> EnvClass:
        """An EnvClass from itself or its name ("structured", "semi_chaotic", "chaotic")."""
        if isinstance(value, EnvClass):
            return value
        for e in EnvClass:
            if value == e.value:
                return e
        raise SceneConfigError(
            f"env_class must be one of {[e.value for e in EnvClass]}, got {value!r}")


@dataclass(frozen=True)
class CablePhysics:
    """Material and contact parameters shared by every cable.

    Attributes:
        radius: Jacket radius [m] (3 mm MPO trunk cable).
        linear_density: Mass per length [kg/m].
        young: Young's modulus of the rod [Pa] (bending stiffness E*pi*r^4/4).
        damping: Rayleigh damping coefficient of the rod elasticity [s].
        friction: Sliding friction coefficient.
    """

    radius: float = 0.0015
    linear_density: float = 0.010
    young: float = 3.0e7
    damping: float = 0.02
    friction: float = 0.4


@dataclass(frozen=True)
class Ranges:
    """Randomization ranges (paper V-A), each (low, high).

    Attributes:
        attachment_height: Zip-tie height above the switch bottom [m].
        bundle_diameter: Bundle diameter at the zip tie [m].
        slack: Cable length beyond the taut route [m].
        bulge: Tilt of the slack's bow from straight down towards the robots [rad] (not a
            paper parameter: it makes cables hang in front of the ports, as in Fig. 1).
    """

    attachment_height: tuple[float, float] = (0.0, 0.10)
    bundle_diameter: tuple[float, float] = (0.01, 0.06)
    slack: tuple[float, float] = (0.03, 0.10)
    bulge: tuple[float, float] = (0.2, 0.8)


@dataclass(frozen=True)
class Bundle:
    """One zip-tie bundle point at the side of the switch.

    Attributes:
        center_world: Centre of the bundle cross-section at the tie [m].
        direction_world: Unit direction the cables run through the tie.
        diameter: Bundle diameter [m] (the drawn one, or wider if the cables need it).
        attachment_height: Tie height above the switch bottom [m].
        slack: Nominal slack of the bundle's cables [m].
        drawn_diameter: The bundle diameter drawn from the randomization range [m].
    """

    center_world: Array
    direction_world: Array
    diameter: float
    attachment_height: float
    slack: float
    drawn_diameter: float


@dataclass(frozen=True)
class CableRoute:
    """The routed rest shape of one cable.

    Attributes:
        name: Flex name, e.g. "cable03".
        port: Port number the cable is plugged into.
        bundle: Index of its bundle.
        points_world: (n_segments + 1) x 3 vertex positions, equal spacing [m].
        length: Cable length between boot and tie [m].
        slack: Length beyond the taut route [m].
        stand_off: Distance the cable runs straight out of the boot [m].
        rgba: Render colour.
    """

    name: str
    port: int
    bundle: int
    points_world: Array
    length: float
    slack: float
    stand_off: float
    rgba: tuple[float, float, float, float]


_COLOURS: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.75, 0.8, 1.0),   # aqua (OM3/OM4)
    (0.95, 0.85, 0.1, 1.0),  # yellow (single mode)
    (0.95, 0.45, 0.1, 1.0),  # orange (OM1/OM2)
    (0.8, 0.2, 0.75, 1.0),   # erika violet (OM4)
    (0.45, 0.85, 0.25, 1.0),  # lime (OM5)
)


def _catmull_rom(points: Array, samples_per_span: int = 60) -> Array:
    """Centripetal Catmull-Rom curve through points[1:-1] (first/last are phantoms)."""
    out = []
    n_spans = len(points) - 3
    for i in range(1, len(points) - 2):
        p0, p1, p2, p3 = points[i - 1], points[i], points[i + 1], points[i + 2]
        t0 = 0.0
        t1 = t0 + max(float(np.linalg.norm(p1 - p0)) ** 0.5, 1e-6)
        t2 = t1 + max(float(np.linalg.norm(p2 - p1)) ** 0.5, 1e-6)
        t3 = t2 + max(float(np.linalg.norm(p3 - p2)) ** 0.5, 1e-6)
        last = i == n_spans
        t = np.linspace(t1, t2, samples_per_span + (1 if last else 0), endpoint=last)[:, None]
        a1 = ((t1 - t) * p0 + (t - t0) * p1) / (t1 - t0)
        a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1)
        a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2)
        b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0)
        b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1)
        out.append(((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1))
    return np.concatenate(out, axis=0)


def _arc_length(curve: Array) -> Array:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])


def _resample(curve: Array, n_segments: int) -> Array:
    s = _arc_length(curve)
    targets = np.linspace(0.0, s[-1], n_segments + 1)
    return np.stack([np.interp(targets, s, curve[:, k]) for k in range(3)], axis=1)


HARNESS_LAYERS = 8
"""Cables run sideways in a harness at most this many cables deep: the cable ranked k-th
from the bundle side stands off by layer k mod 8 and runs one cable gap lower per full
harness row (k div 8), instead of every cable in its own layer further out."""

_RUN_FRACTION = 0.5
"""Fraction of the sideways distance a cable runs level before its slack bows it."""


def _route_curve(start: Array, out_dir: Array, stand_off: float, tie: Array,
                 through_dir: Array, sag: float, bulge: float, tier: float = 0.0) -> Array:
    """The route; the slack displaces the middle way-point by `sag` [m], tilted `bulge`
    [rad] from straight down towards the robots (out of the switch); the sideways run is
    lowered by `tier` [m] (its row in the harness)."""
    lead = 0.03
    w1 = start + stand_off * out_dir
    t_in = tie - lead * through_dir
    # The cable first runs sideways (and up or down towards the tie height) in front of the
    # ports between it and the bundle, then the slack bows it down (and out) to the tie.
    up = np.array([0.0, 0.0, 1.0])
    across = w1 + _RUN_FRACTION * (np.dot(t_in - w1, through_dir) * through_dir
                                   + np.dot(t_in - w1, up) * up) - tier * up
    drop = np.cos(bulge) * np.array([0.0, 0.0, -1.0]) + np.sin(bulge) * out_dir
    mid = 0.5 * (across + t_in) + sag * drop
    pts = np.stack([start - 0.02 * out_dir, start, w1, across, mid, t_in, tie,
                    tie + 0.02 * through_dir])
    return _catmull_rom(pts)


def route_cable(name: str, port: Port, bundle_index: int, tie: Array, through_dir: Array,
                stand_off: float, slack: float, n_segments: int,
                rgba: tuple[float, float, float, float], bulge: float = 0.0,
                tier: float = 0.0) -> CableRoute:
    """Route one cable from the boot of `port` to `tie` with `slack` extra length.

    Its sideways run in front of the ports is lowered by `tier` [m] (its row in the
    harness of cables that stand off equally far).

    The slack bows the middle of the route down and, by `bulge` [rad], out towards the
    robots; its depth is found by bisection so that the rod (the spline
    resampled into `n_segments` edges) is `slack` longer than the taut spline.
    """
    start, out_dir = port.cable_start_world, port.out_dir_world

    def rod(sag: float) -> Array:
        curve = _route_curve(start, out_dir, stand_off, tie, through_dir, sag, bulge, tier)
        return _resample(curve, n_segments)

    def rod_length(sag: float) -> float:
        return float(np.sum(np.linalg.norm(np.diff(rod(sag), axis=0), axis=1)))

    taut = float(_arc_length(_route_curve(start, out_dir, stand_off, tie, through_dir,
                                          0.0, bulge, tier))[-1])
    target = taut + slack
    lo, hi = 0.0, 0.6
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if rod_length(mid) < target:
            lo = mid
        else:
            hi = mid
    points = rod(0.5 * (lo + hi))
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    return CableRoute(name=name, port=port.number, bundle=bundle_index, points_world=points,
                      length=length, slack=length - taut, stand_off=stand_off, rgba=rgba)


def _disc_slots(n: int, radius: float) -> Array:
    """n points spread evenly over a disc (Vogel spiral), as (u, v) offsets [m]."""
    if n == 1:
        return np.zeros((1, 2))
    k = np.arange(n) + 0.5
    r = radius * np.sqrt(k / n)
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def _spread(slots: Array, min_distance: float) -> Array:
    """Scale slot offsets up until no two are closer than `min_distance` [m]."""
    if len(slots) < 2:
        return slots
    d = np.linalg.norm(slots[:, None, :] - slots[None, :, :], axis=2)
    closest = float(np.min(d[np.triu_indices(len(slots), 1)]))
    return slots * max(1.0, min_distance / max(closest, 1e-9))


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def route_cables(layout: SwitchLayout, ports: Sequence[int], env_class: EnvClass,
                 n_segments: int, rng: np.random.Generator, *, side: str = "left",
                 physics: CablePhysics | None = None,
                 ranges: Ranges | None = None) -> tuple[list[CableRoute], list[Bundle]]:
    """Route one cable per port in `ports` to zip-tie bundles at one side of the switch.

    Args:
        layout: The switch.
        ports: Port numbers that carry a cable (one cable each, in this order).
        env_class: How the cables are organized (paper VI-B).
        n_segments: Rod edges per cable.
        rng: Source of every random draw.
        side: "left" or "right" (as seen from the robots): where the bundles are.
        physics: Cable material (for the radius); defaults to `CablePhysics()`.
        ranges: Randomization ranges; defaults to the paper's.

    Returns:
        The cable routes (in the order of `ports`) and the bundles.
    """
    phys = physics or CablePhysics()
    rg = ranges or Ranges()
    if side not in ("left", "right"):
        raise SceneConfigError(f"bundle side must be 'left' or 'right', got {side!r}")
    sign = 1.0 if side == "left" else -1.0
    through = np.array([0.0, sign, 0.0])
    port_objs = [layout.port(n) for n in ports]
    n = len(port_objs)
    face = layout.face_center_world
    gap = 2.0 * phys.radius + 0.001

    # Bundles: structured -> one per row; otherwise one for all cables.
    if env_class is EnvClass.STRUCTURED:
        groups = [[i for i, p in enumerate(port_objs) if p.row == r] for r in (0, 1)]
        groups = [g for g in groups if g]
    else:
        groups = [list(range(n))]
    bundles: list[Bundle] = []
    group_slots: list[Array] = []
    x_next = face[0] - 0.012
    for members in groups:
        drawn = _uniform(rng, rg.bundle_diameter)
        height = _uniform(rng, rg.attachment_height)
        slack_b = _uniform(rng, rg.slack)
        # Cables cannot be squeezed tighter than touching: spread the slots if needed.
        slots = _disc_slots(len(members), max(0.5 * drawn - phys.radius, 0.0))
        slots = _spread(slots, 2.0 * phys.radius + 0.0005)
        diameter = max(drawn, 2.0 * (float(np.max(np.linalg.norm(slots, axis=1)))
                                     + phys.radius))
        center = np.array([x_next - 0.5 * diameter, face[1] + sign * layout.post_center_y,
                           face[2] - 0.5 * CHASSIS_HEIGHT + height])
        x_next = center[0] - 0.5 * diameter - 0.005
        group_slots.append(slots)
        bundles.append(Bundle(center_world=center, direction_world=through, diameter=diameter,
                              attachment_height=height, slack=slack_b,
                              drawn_diameter=drawn))

    colours = [_COLOURS[int(k)] for k in rng.integers(0, len(_COLOURS), size=n)]
    bulges = rng.uniform(rg.bulge[0], rg.bulge[1], size=n)
    stand_off = np.zeros(n)
    tier = np.zeros(n)
    tie = np.zeros((n, 3))
    slack = np.zeros(n)
    chaotic = env_class is EnvClass.CHAOTIC
    for b, members in enumerate(groups):
        bundle = bundles[b]
        # Distance of each cable's port from the bundle side: far cables stand off further
        # so that, organized, they pass in front of the near cables without crossing.
        dist = np.array([abs(bundle.center_world[1] - port_objs[i].pose_world.translation[1])
                         for i in members])
        order = [members[k] for k in np.argsort(dist, kind="stable")]  # near first
        if chaotic:
            order = [order[k] for k in rng.permutation(len(order))]
        else:
            _swap_same_row_neighbours(order, port_objs, rng)
        slots = group_slots[b]
        # Slot order: nearest the panel (largest x) first, so near cables stay near.
        slot_order = np.argsort(-slots[:, 0], kind="stable")
        if chaotic:
            slot_order = rng.permutation(len(members))
        base = 0.012 + 0.004 * b
        for rank, i in enumerate(order):
            layer, row = rank % HARNESS_LAYERS, rank // HARNESS_LAYERS
            stand_off[i] = base + layer * gap
            tier[i] = row * gap
            u, v = slots[slot_order[rank]]
            tie[i] = bundle.center_world + np.array([u, 0.0, v])
            s = bundle.slack * float(rng.uniform(0.85, 1.15)) if not chaotic else \
                _uniform(rng, rg.slack)
            slack[i] = float(np.clip(s, rg.slack[0], rg.slack[1]))

    routes = []
    bundle_of = {i: b for b, members in enumerate(groups) for i in members}
    for i, port in enumerate(port_objs):
        routes.append(route_cable(f"cable{i:02d}", port, bundle_of[i], tie[i], through,
                                  float(stand_off[i]), float(slack[i]), n_segments,
                                  colours[i], float(bulges[i]), float(tier[i])))
    return routes, bundles


def _swap_same_row_neighbours(order: list[int], ports: Sequence[Port],
                              rng: np.random.Generator) -> None:
    """Swap up to two random pairs of same-row neighbours in `order` (in place)."""
    n_swaps = int(rng.integers(0, 3))
    for _ in range(n_swaps):
        if len(order) < 2:
            return
        k = int(rng.integers(0, len(order) - 1))
        for j in range(k + 1, len(order)):
            if ports[order[j]].row == ports[order[k]].row:
                order[k], order[j] = order[j], order[k]
                break


def cable_xml(route: CableRoute, physics: CablePhysics) -> str:
    """A `<flexcomp>` rod for `route`, with both end edges pinned to the world."""
    n = len(route.points_world) - 1
    if n < 3:
        raise SceneConfigError(f"a cable needs at least 3 segments, got {n}")
    mass = physics.linear_density * route.length
    elements = " ".join(f"{i} {i + 1}" for i in range(n))
    return (
        f'<flexcomp name="{route.name}" type="direct" dim="1" '
        f'point="{vec(route.points_world.reshape(-1))}" element="{elements}" '
        f'radius="{num(physics.radius)}" mass="{num(mass)}" rgba="{vec(route.rgba)}">\n'
        f'<edge equality="true"/>\n'
        f'<elasticity young="{num(physics.young)}" damping="{num(physics.damping)}"/>\n'
        f'<contact {CABLE_CONTACT} condim="3" friction="{num(physics.friction)}" '
        f'selfcollide="none"/>\n'
        f'<pin id="0 1 {n - 1} {n}"/>\n'
        f'</flexcomp>')

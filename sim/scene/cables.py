"""Randomized, spline-routed cables as MuJoCo 4 flex rods (discrete elastic rods).

Each cable leaves the boot of its port's transceiver along the port axis, runs out to a
stand-off, then sideways to a zip-tie bundle at the side of the switch, sagging under its
slack in between (paper V-A: "Cable geometry is determined using a spline model"). The
route is a centripetal Catmull-Rom spline through those way-points, smoothed until it
bends nowhere tighter than the cable kind's minimum bend radius, and resampled into rod
edges that are short near the target port (where the clearance metric looks) and long
elsewhere. Both end edges are pinned (the boot and the zip tie clamp the cable's
direction). The rest shape is the cable's natural one (straight, `CablePhysics.rest_shape`),
not the route: a pushed cable does not spring back to where it was routed, it
stays where its own stiffness, the other cables and friction leave it.

Randomization (paper V-A), drawn per bundle: attachment height of the zip tie above the
bottom of the switch chassis in (0, 10) cm, bundle diameter in (1, 6) cm, slack (cable
length beyond the taut route) in (3, 10) cm. Environment classes (paper VI-B):

- structured: each row has its own bundle; cables keep their order (no crossings except
  a few swapped same-row neighbours).
- semi_chaotic: one bundle for all cables, ordered, a few same-row swaps.
- chaotic: one bundle, no organization: stand-offs, bundle slots and slack are shuffled
  across both rows, so cables cross and start interleaved.

Every material and geometric value, with its source, is listed in docs/fidelity.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.sim.scene.errors import SceneBuildError, SceneConfigError
from bt_cable.sim.scene.switch import CABLE_START_OFFSET, CHASSIS_HEIGHT, Port, SwitchLayout
from bt_cable.sim.scene.xmlfmt import num, vec
from bt_cable.task import EnvClass

Array = npt.NDArray[np.float64]

CABLE_CONTACT = 'contype="2" conaffinity="3"'
"""Cables collide with scenery, arms and tools (bit 1) and with each other (bit 2)."""


@dataclass(frozen=True)
class CablePhysics:
    """Material and contact parameters shared by every cable of a scene (one cable kind).

    The defaults are the fibre kind (`CABLE_KINDS["fibre"]`): a 3.0 mm AOC / MPO cable.
    Sources for each value are in docs/fidelity.md.

    Attributes:
        kind: Name of the cable kind.
        radius: Jacket radius [m].
        linear_density: Mass per length [kg/m].
        young: Young's modulus of the rod [Pa] (bending stiffness E*pi*r^4/4).
        damping: Rayleigh damping coefficient of the rod elasticity [s].
        friction: Sliding friction coefficient of the jacket (on jacket and on metal: MuJoCo
            takes the larger of the two geoms' coefficients).
        min_bend_radius: Smallest bend radius the routes may have [m] (the kind's
            installed, static minimum bend radius).
        rest_shape: "straight" (the cable's natural shape: pushed, it stays where its
            stiffness, the other cables and friction leave it) or "routed" (it springs
            back to its route, as bt-cable's scenes did before).
    """

    kind: str = "fibre"
    radius: float = 0.0015
    linear_density: float = 0.010
    young: float = 3.0e7
    damping: float = 0.02
    friction: float = 0.4
    min_bend_radius: float = 0.030
    rest_shape: str = "straight"

    def validate(self) -> None:
        """Raises SceneConfigError naming the first field out of its range."""
        for name in ("radius", "linear_density", "young", "min_bend_radius"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and np.isfinite(value)):
                raise SceneConfigError(f"physics.{name} must be a positive number, got {value!r}")
        for name in ("damping", "friction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and np.isfinite(value)):
                raise SceneConfigError(f"physics.{name} must be a number >= 0, got {value!r}")
        if self.rest_shape not in REST_SHAPES:
            raise SceneConfigError(
                f"physics.rest_shape must be one of {list(REST_SHAPES)}, got {self.rest_shape!r}")


REST_SHAPES = ("straight", "routed")
"""Rest shapes a cable can have (`CablePhysics.rest_shape`)."""

CABLE_KINDS: dict[str, CablePhysics] = {
    "fibre": CablePhysics(),
    "dac": CablePhysics(kind="dac", radius=0.00325, linear_density=0.045, young=6.0e7,
                        damping=0.02, friction=0.4, min_bend_radius=0.050),
}
"""Cable kinds by name: "fibre" (3.0 mm AOC / MPO, the default) and "dac" (40G QSFP+
direct-attach copper, 6.5 mm). Values and sources: docs/fidelity.md."""


def cable_kind(name: str) -> CablePhysics:
    """The CablePhysics of the kind called `name`.

    Raises:
        SceneConfigError: Naming the kinds there are.
    """
    try:
        return CABLE_KINDS[name]
    except KeyError:
        raise SceneConfigError(
            f"cable kind must be one of {sorted(CABLE_KINDS)}, got {name!r}") from None


@dataclass(frozen=True)
class Discretisation:
    """How a route is cut into rod edges.

    Either `segments` uniform edges per cable (the reference discretisation), or edges of
    `edge_length` that shrink to `port_edge_length` where the cable passes within
    `port_zone_radius` of the target port's axis (the clearance region is seen there).

    Attributes:
        segments: Uniform edges per cable, or None for the graded spacing.
        edge_length: Edge length away from the port [m].
        port_edge_length: Edge length near the port axis [m].
        port_zone_radius: Distance from the port axis within which edges are short [m].
    """

    segments: int | None = None
    edge_length: float = 0.02
    port_edge_length: float = 0.005
    port_zone_radius: float = 0.04

    def validate(self) -> None:
        """Raises SceneConfigError naming the first field out of its range."""
        if self.segments is not None:
            if not isinstance(self.segments, int) or not 3 <= self.segments <= 200:
                raise SceneConfigError(
                    f"segments must be an integer in 3..200, got {self.segments!r}")
            return
        for name, lo, hi in (("edge_length", 0.002, 0.1), ("port_edge_length", 0.001, 0.1),
                             ("port_zone_radius", 0.0, 0.3)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and lo <= value <= hi):
                raise SceneConfigError(f"{name} must be in [{lo}, {hi}] m, got {value!r}")
        if self.port_edge_length > self.edge_length:
            raise SceneConfigError(
                f"port_edge_length ({self.port_edge_length} m) must not exceed edge_length "
                f"({self.edge_length} m)")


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
        points_world: Rod vertex positions, boot to tie, (edges + 1) x 3 [m].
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
    """`n_segments` + 1 points along `curve` at equal arc length."""
    s = _arc_length(curve)
    targets = np.linspace(0.0, s[-1], n_segments + 1)
    return np.stack([np.interp(targets, s, curve[:, k]) for k in range(3)], axis=1)


_SMOOTH_SPACING = 0.002
"""Spacing of the working polyline on which routes are smoothed [m]."""
_SMOOTH_SIGMAS = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
"""Gaussian widths tried in turn, as fractions of the minimum bend radius."""


def bend_radii(points: Array) -> Array:
    """Discrete bend radius [m] at each interior vertex of a polyline (inf where straight).

    The radius of the circle through a vertex with the turning angle theta between its two
    edges, spread over their mean length l: l / theta.
    """
    e = np.diff(points, axis=0)
    lengths = np.linalg.norm(e, axis=1)
    u = e / np.maximum(lengths, 1e-12)[:, None]
    cos = np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0)
    theta = np.arccos(cos)
    mean = 0.5 * (lengths[:-1] + lengths[1:])
    with np.errstate(divide="ignore"):
        return np.where(theta > 1e-9, mean / np.maximum(theta, 1e-12), np.inf)


def _gaussian_smooth(points: Array, sigma: float) -> Array:
    """Smooth a uniformly spaced polyline, keeping both end points and end tangents.

    The polyline is extended past each end by its point reflection about that end (an
    odd extension), so the smoothed curve still passes through the ends in the direction
    it left them.
    """
    k = max(1, int(np.ceil(3.0 * sigma / _SMOOTH_SPACING)))
    k = min(k, len(points) - 2)
    x = np.arange(-k, k + 1) * _SMOOTH_SPACING
    w = np.exp(-0.5 * (x / sigma) ** 2)
    w /= w.sum()
    head = 2.0 * points[0] - points[k:0:-1]
    tail = 2.0 * points[-1] - points[-2:-k - 2:-1]
    ext = np.concatenate([head, points, tail])
    out = np.stack([np.convolve(ext[:, c], w, mode="valid") for c in range(3)], axis=1)
    out[0], out[-1] = points[0], points[-1]
    return out


def limit_bend(curve: Array, min_radius: float, width: float | None = None) -> tuple[Array, float]:
    """`curve` smoothed until it bends nowhere tighter than `min_radius` [m], if it can be.

    Tries Gaussian widths of `_SMOOTH_SIGMAS` bend radii in turn (or only `width` [m]
    when given). Returns a polyline at `_SMOOTH_SPACING`, ends and end directions kept,
    and the width used (0: the curve needed none). Where the way-points leave no room (a
    slack loop narrower than the bend allows), the widest smoothing is returned: the
    cable's straight rest shape opens such a loop when the scene settles (the settled
    shape is what the bend-radius test checks).
    """
    s = _arc_length(curve)
    n = max(8, int(np.ceil(s[-1] / _SMOOTH_SPACING)))
    points = _resample(curve, n)
    widths = [width] if width is not None else \
        [0.0] + [f * min_radius for f in _SMOOTH_SIGMAS]
    smoothed, used = points, 0.0
    for used in widths:
        # Smoothing shortens the curve a little: re-space it before measuring.
        smoothed = _resample(_gaussian_smooth(points, used), n) if used > 0 else points
        if np.min(bend_radii(smoothed)) >= min_radius:
            break
    return smoothed, used


def _graded_vertices(curve: Array, disc: Discretisation, axis_origin: Array | None,
                     axis_dir: Array | None, n_edges: int | None = None) -> Array:
    """Rod vertices along `curve`: `disc.port_edge_length` apart within
    `disc.port_zone_radius` of the port axis line, `disc.edge_length` elsewhere, with a
    smooth change in between (no edge more than ~1.5x its neighbour); `n_edges` fixes
    the number of edges (else it follows from the spacing)."""
    if disc.segments is not None:
        return _resample(curve, disc.segments)
    s = _arc_length(curve)
    h = np.full(len(curve), disc.edge_length)
    if axis_origin is not None and axis_dir is not None:
        d = curve - axis_origin
        dist = np.linalg.norm(d - np.outer(d @ axis_dir, axis_dir), axis=1)
        h = np.where(dist < disc.port_zone_radius, disc.port_edge_length, disc.edge_length)
    # Grade the spacing: density 1/h blurred over two long edges.
    density = 1.0 / h
    window = 2.0 * disc.edge_length
    ds = max(float(np.median(np.diff(s))), 1e-6)
    k = max(1, round(window / ds))
    kernel = np.ones(2 * k + 1) / (2 * k + 1)
    padded = np.concatenate([np.full(k, density[0]), density, np.full(k, density[-1])])
    density = np.maximum(np.convolve(padded, kernel, mode="valid"), 1.0 / h)
    count = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(s))])
    n = max(3, round(float(count[-1]))) if n_edges is None else n_edges
    targets = np.interp(np.linspace(0.0, count[-1], n + 1), count, s)
    return np.stack([np.interp(targets, s, curve[:, c]) for c in range(3)], axis=1)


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
                stand_off: float, slack: float, disc: Discretisation,
                rgba: tuple[float, float, float, float], bulge: float = 0.0,
                tier: float = 0.0, min_bend_radius: float = 0.0,
                target: Port | None = None) -> CableRoute:
    """Route one cable from the boot of `port` to `tie` with `slack` extra length.

    Its sideways run in front of the ports is lowered by `tier` [m] (its row in the
    harness of cables that stand off equally far). The route is smoothed until it bends
    nowhere tighter than `min_bend_radius` [m], and cut into edges by `disc` (short ones
    near the axis of `target`, the target port).

    The slack bows the middle of the route down and, by `bulge` [rad], out towards the
    robots; its depth is found by bisection so that the rod is `slack` longer than the
    taut (smoothed) route.
    """
    start, out_dir = port.cable_start_world, port.out_dir_world
    width: float | None = None  # the smoothing width, fixed once the sag is bracketed

    def curve(sag: float) -> Array:
        raw = _route_curve(start, out_dir, stand_off, tie, through_dir, sag, bulge, tier)
        return limit_bend(raw, min_bend_radius, width)[0] if min_bend_radius > 0 else raw

    axis_origin = axis_dir = None
    if target is not None:
        axis_origin, axis_dir = target.pose_world.translation, target.out_dir_world

    def rod(sag: float, n_edges: int | None = None) -> Array:
        return _graded_vertices(curve(sag), disc, axis_origin, axis_dir, n_edges)

    def length(points: Array) -> float:
        return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))

    taut = float(_arc_length(curve(0.0))[-1])
    target_length = taut + slack
    # Bracket the sag from below: far deeper sags than needed fold the route into a
    # hairpin that no smoothing can open to the bend radius.
    lo, hi = 0.0, 0.02
    while hi < 0.6 and length(rod(hi)) < target_length:
        lo, hi = hi, 2.0 * hi
    # The edge count follows the spacing and the smoothing width the bend: hold both fixed
    # (as needed at the deepest sag bracketed) while bisecting, so that the rod length is
    # continuous in the sag.
    if min_bend_radius > 0:
        width = limit_bend(_route_curve(start, out_dir, stand_off, tie, through_dir, hi,
                                        bulge, tier), min_bend_radius)[1]
    n_edges = len(rod(hi)) - 1
    taut = float(_arc_length(curve(0.0))[-1])
    target_length = taut + slack
    lo = 0.0
    while hi < 0.6 and length(rod(hi, n_edges)) < target_length:
        lo, hi = hi, 2.0 * hi
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        if length(rod(mid, n_edges)) < target_length:
            lo = mid
        else:
            hi = mid
    points = rod(0.5 * (lo + hi), n_edges)
    rod_length = length(points)
    return CableRoute(name=name, port=port.number, bundle=bundle_index, points_world=points,
                      length=rod_length, slack=rod_length - taut, stand_off=stand_off,
                      rgba=rgba)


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
                 disc: Discretisation | int, rng: np.random.Generator, *,
                 side: str = "left", physics: CablePhysics | None = None,
                 ranges: Ranges | None = None,
                 target_port: int | None = None) -> tuple[list[CableRoute], list[Bundle]]:
    """Route one cable per port in `ports` to zip-tie bundles at one side of the switch.

    Args:
        layout: The switch.
        ports: Port numbers that carry a cable (one cable each, in this order).
        env_class: How the cables are organized (paper VI-B).
        disc: How routes are cut into rod edges (an int: that many uniform edges).
        rng: Source of every random draw.
        side: "left" or "right" (as seen from the robots): where the bundles are.
        physics: Cable material (for the radius); defaults to `CablePhysics()`.
        ranges: Randomization ranges; defaults to the paper's.
        target_port: The port whose axis the short edges gather around (None: none).

    Returns:
        The cable routes (in the order of `ports`) and the bundles.
    """
    phys = physics or CablePhysics()
    rg = ranges or Ranges()
    if isinstance(disc, int):
        disc = Discretisation(segments=disc)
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
    # The zip ties hold the bundles on the rack's side cable manager in line with the
    # harness: as far out of the face as the boots end plus one bend radius (where the
    # innermost cable has turned sideways), so no cable has to double back to its tie.
    x_next = face[0] - (CABLE_START_OFFSET + phys.min_bend_radius) + 0.5 * HARNESS_LAYERS * gap
    for members in groups:
        drawn = _uniform(rng, rg.bundle_diameter)
        height = _uniform(rng, rg.attachment_height)
        slack_b = _uniform(rng, rg.slack)
        # Cables cannot be squeezed tighter than touching: spread the slots if needed.
        slots = _disc_slots(len(members), max(0.5 * drawn - phys.radius, 0.0))
        slots = _spread(slots, 2.0 * phys.radius + 0.0005)
        diameter = max(drawn, 2.0 * (float(np.max(np.linalg.norm(slots, axis=1)))
                                     + phys.radius))
        center = np.array([x_next - 0.5 * diameter,
                           face[1] + sign * (layout.post_center_y + phys.min_bend_radius),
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
        # A cable leaves its boot along the port axis and must turn sideways no tighter
        # than its minimum bend radius: the innermost layer stands off that far.
        base = max(0.012, phys.min_bend_radius) + 0.004 * b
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
    target = layout.port(target_port) if target_port is not None else None
    for i, port in enumerate(port_objs):
        routes.append(route_cable(cable_name(i), port, bundle_of[i], tie[i], through,
                                  float(stand_off[i]), float(slack[i]), disc,
                                  colours[i], float(bulges[i]), float(tier[i]),
                                  min_bend_radius=phys.min_bend_radius, target=target))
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


CABLE_PREFIX = "cable"
"""Name prefix of every cable: cable i is the flex `cable<ii>` (its vertex bodies
`cable<ii>_<k>`)."""


def cable_name(index: int) -> str:
    """Flex name of cable `index`: `cable00`, `cable01`, ..."""
    return f"{CABLE_PREFIX}{index:02d}"


def cables_spec(routes: Sequence[CableRoute], physics: CablePhysics, *,
                edge_timeconst: float) -> mujoco.MjSpec:
    """A model holding the cables: one `<flexcomp>` rod per route, both end edges pinned
    to the world, to attach into the scene with the prefix `CABLE_PREFIX`.

    The rods stay MJCF text parsed into a spec: in MuJoCo 4.1 `MjsBody.make_flex` takes
    no vertex list, element list or pins (a `type="direct"` flexcomp), and building the
    same rods from `add_flex`, bodies and joints by hand would repeat what the flexcomp
    expansion does. Each flexcomp is named by its cable's number, so that the attachment
    prefix gives it its scene name `route.name`. One model for all cables: each
    attachment costs time that grows with the scene, one is cheaper than one per cable.

    Args:
        routes: The cables' routes (their vertices); each `route.name` is `cable_name(i)`.
        physics: The cable kind's material.
        edge_timeconst: Time constant of the constraint that keeps every edge at its
            length [s] (MuJoCo solref): a cable does not stretch, so the stiffest value
            the step resolves stably, two physics steps, stands for "inextensible".

    Raises:
        SceneConfigError: A route with fewer than 3 segments, or not named `cable<ii>`.
        SceneBuildError: If MuJoCo rejects the rods.
    """
    rods = []
    for route in routes:
        n = len(route.points_world) - 1
        if n < 3:
            raise SceneConfigError(f"a cable needs at least 3 segments, got {n}")
        number = route.name.removeprefix(CABLE_PREFIX)
        if not (route.name.startswith(CABLE_PREFIX) and number.isdigit()):
            raise SceneConfigError(
                f"cable names must be {CABLE_PREFIX!r} and a number, got {route.name!r}")
        mass = physics.linear_density * route.length
        elements = " ".join(f"{i} {i + 1}" for i in range(n))
        rods.append(
            f'<flexcomp name="{number}" type="direct" dim="1" '
            f'point="{vec(route.points_world.reshape(-1))}" element="{elements}" '
            f'radius="{num(physics.radius)}" mass="{num(mass)}" rgba="{vec(route.rgba)}">\n'
            f'<edge equality="true" solref="{num(edge_timeconst)} 1" '
            'solimp="0.99 0.999 0.001"/>\n'
            f'<elasticity young="{num(physics.young)}" damping="{num(physics.damping)}"/>\n'
            f'<contact {CABLE_CONTACT} condim="3" friction="{num(physics.friction)}" '
            f'selfcollide="none"/>\n'
            f'<pin id="0 1 {n - 1} {n}"/>\n'
            '</flexcomp>')
    xml = '<mujoco model="cables">\n<worldbody>\n' + "\n".join(rods) + \
        "\n</worldbody>\n</mujoco>\n"
    try:
        return mujoco.MjSpec.from_string(xml)
    except ValueError as exc:
        raise SceneBuildError(f"the cables do not parse: {exc}") from exc


_BENDING_RECORD = 10
"""Numbers per interior vertex in `MjModel.flex_bending` of a 1-D flex (MuJoCo 4.1): the
three vertex indices, -1, the bending stiffness, the two material-frame components of the
rest curvature, the twist dof, the twist stiffness and the rest twist. MuJoCo bends a rod
towards the shape it was compiled in wherever the stored rest curvature is not zero (its
value is not used otherwise, so a rest shape between straight and routed cannot be set
here)."""


def make_rest_shape_straight(model: mujoco.MjModel, flex_id: int, points: Array) -> None:
    """Make one cable rod's rest shape straight and untwisted (its natural shape).

    MuJoCo takes a rod's rest shape from the shape it is compiled in (the route); this
    zeroes the stored rest curvature and twist, so the rod resists bending away from
    straight instead of away from its route.

    Args:
        model: The compiled model (changed in place).
        flex_id: The cable's flex.
        points: The vertex positions it was compiled with [m] (to check the layout).

    Raises:
        SceneBuildError: If the model's bending data is not laid out as this MuJoCo
            version's is known to be (checked against the curvature of `points`).
    """
    adr = int(model.flex_bendingadr[flex_id])
    count = round(float(model.flex_bending[adr]))
    block = model.flex_bending[adr + 1: adr + 1 + count * _BENDING_RECORD]
    records = block.reshape(count, _BENDING_RECORD) if count == len(points) - 2 else None
    e = np.diff(points, axis=0)
    u = e / np.linalg.norm(e, axis=1)[:, None]
    theta = np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0))
    expected = 2.0 * np.tan(0.5 * theta)
    if records is None or not (
            np.array_equal(records[:, 0:3], np.stack([np.arange(count) + k for k in range(3)],
                                                     axis=1))
            and np.allclose(np.hypot(records[:, 5], records[:, 6]), expected, atol=1e-4)):
        raise SceneBuildError(
            f"flex {flex_id}: MuJoCo {mujoco.__version__}'s rod bending data is not laid out "
            "as bt-cable expects; cannot make the cables' rest shape straight")
    records[:, 5:7] = 0.0
    records[:, 9] = 0.0

"""The scenario and the static world: building fronts, parked cars, poles, trees,
hedges, curbs and guard rails along both sides of the road.

Everything the radar can see is a *primitive*: a straight surface piece (a segment with
an outward normal, one- or two-sided) or a round body (a blob: centre and radius). Long
surfaces are cut into pieces of at most :data:`PIECE` m so that the range, and hence the
cell spacing, is nearly constant along each piece. Every static object is labelled STATIC:
RadarScenes annotates moving road users only, and parked cars are static.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import config as C
from .road import Path

PIECE = 4.0
"""Maximum length (m) of one surface piece."""


@dataclass
class Primitives:
    """Struct of arrays of surface pieces. For a blob, ``(ax, ay)`` is the centre and
    ``radius > 0``; for a segment ``radius == 0`` and the outward normal is the left
    normal of ``a -> b`` rotated clockwise (``(dy, -dx)``: counter-clockwise polygons
    face outwards)."""

    ax: np.ndarray
    ay: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    radius: np.ndarray
    two_sided: np.ndarray
    material: np.ndarray
    obj: np.ndarray
    rcs_offset: np.ndarray
    corner: np.ndarray  # bit 0: a is a corner of the object, bit 1: b is

    def __len__(self) -> int:
        return int(self.ax.size)

    def take(self, idx: np.ndarray) -> "Primitives":
        """The primitives at ``idx``."""
        return Primitives(*(getattr(self, f)[idx] for f in _PRIM_FIELDS))


_PRIM_FIELDS = ("ax", "ay", "bx", "by", "radius", "two_sided", "material", "obj", "rcs_offset", "corner")


class PrimitiveBuilder:
    """Accumulates primitives of many objects, then :meth:`build` concatenates them."""

    def __init__(self, rng: np.random.Generator, object_rcs_std: float):
        self.rng = rng
        self.std = object_rcs_std
        self.parts: list[tuple] = []
        self.n_objects = 0
        self.parked: list[tuple[float, float, float, float, float, int]] = []

    def _new_object(self) -> tuple[int, float]:
        oid = self.n_objects
        self.n_objects += 1
        return oid, float(self.rng.normal(0.0, self.std))

    def polyline(
        self,
        x: np.ndarray,
        y: np.ndarray,
        material: int,
        two_sided: bool,
        closed: bool = False,
        corners: np.ndarray | None = None,
    ) -> None:
        """One object made of the polyline's edges, each cut into pieces <= PIECE m.

        ``corners``: indices of the vertices that are corners of the object (dihedral
        reflectors); default: every vertex of a closed polygon, none of an open one.
        """
        oid, off = self._new_object()
        nv = len(x)
        is_corner = np.zeros(nv + 1, dtype=bool)
        if corners is not None:
            is_corner[np.asarray(corners)] = True
        elif closed:
            is_corner[:] = True
        x, y = np.asarray(x, float), np.asarray(y, float)
        if closed:
            x, y = np.append(x, x[0]), np.append(y, y[0])
            is_corner[nv] = is_corner[0]
        seg = np.hypot(np.diff(x), np.diff(y))
        k = np.maximum(1, np.ceil(seg / PIECE).astype(np.int64))  # pieces per edge
        e = np.repeat(np.arange(seg.size), k)
        j = np.arange(e.size) - np.repeat(np.cumsum(k) - k, k)
        f0, f1 = j / k[e], (j + 1) / k[e]
        dx, dy = np.diff(x)[e], np.diff(y)[e]
        ax, ay = x[e] + f0 * dx, y[e] + f0 * dy
        bx, by = x[e] + f1 * dx, y[e] + f1 * dy
        cn = ((j == 0) & is_corner[e]).astype(np.int64) | (((j == k[e] - 1) & is_corner[e + 1]).astype(np.int64) << 1)
        n = ax.size
        self.parts.append(
            (
                ax,
                ay,
                bx,
                by,
                np.zeros(n),
                np.full(n, two_sided),
                np.full(n, material),
                np.full(n, oid),
                np.full(n, off),
                cn,
            )
        )

    def blobs(self, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray, material: int) -> None:
        """Round bodies, one object each."""
        n = np.asarray(cx).size
        if n == 0:
            return
        oids = self.n_objects + np.arange(n)
        self.n_objects += n
        off = self.rng.normal(0.0, self.std, n)
        z = np.zeros(n)
        self.parts.append(
            (
                np.asarray(cx, float),
                np.asarray(cy, float),
                z,
                z,
                np.asarray(radius, float),
                np.zeros(n, bool),
                np.full(n, material),
                oids,
                off,
                np.zeros(n, np.int64),
            )
        )

    def build(self) -> Primitives:
        """Concatenate everything added so far."""
        if not self.parts:
            e = np.zeros(0)
            return Primitives(e, e, e, e, e, e.astype(bool), e.astype(int), e.astype(int), e, e.astype(int))
        cols = [np.concatenate([p[i] for p in self.parts]) for i in range(len(_PRIM_FIELDS))]
        cols[5] = cols[5].astype(bool)
        cols[6] = cols[6].astype(np.int64)
        cols[7] = cols[7].astype(np.int64)
        cols[9] = cols[9].astype(np.int64)
        return Primitives(*cols)


@dataclass(frozen=True)
class Scenario:
    """The kind of road a sequence drives on, drawn once per sequence."""

    env: str  # "urban", "arterial" or "rural"
    lanes: int  # lanes per direction
    lane_width: float
    parking: tuple[bool, bool]  # (right, left) parking lane present
    sidewalk: bool
    curviness: float
    building_fill: float  # fraction of the frontage with buildings
    parked_fill: float  # fraction of the parking lane occupied
    trees: bool
    traffic: float  # multiplier of vehicle densities
    vrus: float  # multiplier of pedestrian / cyclist densities

    @property
    def half_width(self) -> float:
        """Carriageway half width (m): the centreline divides the two directions."""
        return self.lanes * self.lane_width

    def curb(self, side: int) -> float:
        """Lateral distance of the curb on ``side`` (-1 right, +1 left)."""
        park = self.parking[0 if side < 0 else 1]
        return self.half_width + (2.3 if park else 0.3)


def draw_scenario(rng: np.random.Generator, cfg: C.SimConfig) -> Scenario:
    """Draw the environment: urban 55 %, arterial 30 %, rural 15 %."""
    env = str(rng.choice(["urban", "arterial", "rural"], p=[0.55, 0.30, 0.15]))
    if env == "urban":
        return Scenario(
            env,
            1,
            float(rng.uniform(3.0, 3.5)),
            (rng.random() < 0.85, rng.random() < 0.7),
            True,
            0.5,
            float(rng.uniform(0.6, 0.9)),
            float(rng.uniform(0.4, 0.9)),
            rng.random() < 0.5,
            cfg.traffic_scale * float(rng.uniform(0.6, 1.2)),
            cfg.vru_scale * float(rng.uniform(0.8, 1.6)),
        )
    if env == "arterial":
        return Scenario(
            env,
            2,
            3.5,
            (rng.random() < 0.4, rng.random() < 0.4),
            True,
            0.3,
            float(rng.uniform(0.5, 0.8)),
            float(rng.uniform(0.3, 0.7)),
            rng.random() < 0.5,
            cfg.traffic_scale * float(rng.uniform(0.7, 1.1)),
            cfg.vru_scale * float(rng.uniform(0.5, 1.0)),
        )
    return Scenario(
        env,
        1,
        3.5,
        (False, False),
        False,
        0.7,
        float(rng.uniform(0.0, 0.15)),
        0.0,
        False,
        cfg.traffic_scale * float(rng.uniform(0.6, 1.2)),
        cfg.vru_scale * float(rng.uniform(0.1, 0.3)),
    )


@dataclass
class StaticWorld:
    """The static primitives and the side streets (``intersections``: station, side)."""

    prims: Primitives
    centre_x: np.ndarray = field(repr=False)
    centre_y: np.ndarray = field(repr=False)
    half_extent: np.ndarray = field(repr=False)
    intersections: list[tuple[float, int]]
    n_objects: int
    parked: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)), repr=False)
    """One row per parked vehicle: centre x, y (m), heading (rad), length, width (m) and
    material id (annotated as boxes by formats that annotate parked cars: nuScenes)."""


def _stations(rng: np.random.Generator, s0: float, s1: float, length: tuple[float, float], gap: tuple[float, float]):
    """Consecutive (start, end) intervals of random length separated by random gaps."""
    out, s = [], s0 + float(rng.uniform(*gap))
    while s < s1:
        e = s + float(rng.uniform(*length))
        out.append((s, min(e, s1)))
        s = e + float(rng.uniform(*gap))
    return out


def _free(a: float, b: float, blocked: list[tuple[float, float]]) -> bool:
    return all(b < lo or a > hi for lo, hi in blocked)


def build_world(rng: np.random.Generator, road: Path, sc: Scenario, cfg: C.SimConfig) -> StaticWorld:
    """Place the static objects along both sides of ``road`` (see docs/simulator.md)."""
    pb = PrimitiveBuilder(rng, cfg.object_rcs_std)
    L = road.length
    inter: list[tuple[float, int]] = []
    blocked: dict[int, list[tuple[float, float]]] = {-1: [], 1: []}
    if sc.env != "rural":
        s = float(rng.uniform(60, 150))
        while s < L - 20:
            side = int(rng.choice([-1, 1]))
            width = float(rng.uniform(10, 14))
            inter.append((s, side))
            blocked[side].append((s - width / 2, s + width / 2))
            if rng.random() < 0.5:  # a crossroads: both sides open
                blocked[-side].append((s - width / 2, s + width / 2))
            s += float(rng.uniform(80, 220))
    for side in (-1, 1):
        curb = sc.curb(side)
        sidewalk = float(rng.uniform(2.5, 4.0)) if sc.sidewalk else 0.0
        line = curb + sidewalk + float(rng.uniform(0.0, 4.0) if sc.env != "rural" else rng.uniform(8, 25))
        # building fronts: facades follow the road, sides go away from it
        for a, b in _stations(rng, 0.0, L, (8.0, 35.0), (0.0, 6.0)):
            if not _free(a, b, blocked[side]) or rng.random() > sc.building_fill:
                continue
            depth = float(rng.uniform(8.0, 20.0))
            d_front = line + float(rng.uniform(-0.5, 0.5))
            ss = np.linspace(a, b, max(2, int(b - a) + 1))
            fx, fy, _ = road.pose(ss, side * d_front)
            bx, by, _ = road.pose(ss[::-1], side * (d_front + depth))
            xs, ys = np.concatenate([fx, bx]), np.concatenate([fy, by])
            if side < 0:  # keep the polygon counter-clockwise (outward normals)
                xs, ys = xs[::-1], ys[::-1]
            m = len(ss)
            pb.polyline(xs, ys, C.BUILDING, two_sided=False, closed=True, corners=np.array([0, m - 1, m, 2 * m - 1]))
            if line - curb - sidewalk > 2.0 and rng.random() < 0.5:  # front garden hedge or fence
                hx, hy, _ = road.pose(ss, side * (d_front - 1.0))
                pb.polyline(hx, hy, C.VEGETATION if rng.random() < 0.6 else C.GUARD_RAIL, two_sided=True)
        # parked cars (static) in the parking lane
        if sc.parking[0 if side < 0 else 1]:
            s = float(rng.uniform(0, 5))
            while s < L:
                big = rng.random() < 0.08
                ln = float(rng.uniform(5.0, 7.0) if big else rng.uniform(3.8, 5.1))
                wd = float(rng.uniform(1.9, 2.2) if big else rng.uniform(1.65, 1.95))
                if rng.random() < sc.parked_fill and _free(s, s + ln, blocked[side]):
                    _box(
                        pb,
                        road,
                        s + ln / 2,
                        side * (sc.half_width + 1.15),
                        ln,
                        wd,
                        C.LARGE_VEHICLE_BODY if big else C.VEHICLE,
                    )
                s += ln + float(rng.uniform(0.6, 3.0))
        # curbs
        if sc.env != "rural":
            for a, b in _stations(rng, 0.0, L, (20.0, 60.0), (0.0, 1.0)):
                if _free(a, b, blocked[side]):
                    ss = np.linspace(a, b, max(2, int((b - a) / 4) + 1))
                    cx, cy, _ = road.pose(ss, side * curb)
                    pb.polyline(cx, cy, C.CURB, two_sided=True)
        # poles (street lights, signs) and trees
        st = np.cumsum(rng.uniform(5.0, 25.0, int(L / 5) + 2))
        st = st[st < L]
        px, py, _ = road.pose(st, side * (curb + 0.4))
        pb.blobs(px, py, rng.uniform(0.06, 0.15, st.size), C.POLE)
        if sc.trees:
            st = np.cumsum(rng.uniform(7.0, 16.0, int(L / 7) + 2))
            st = st[(st < L) & np.array([_free(v - 1, v + 1, blocked[side]) for v in st], bool)]
            tx, ty, _ = road.pose(st, side * (curb + min(1.2, max(sidewalk - 0.8, 0.6))))
            pb.blobs(tx, ty, rng.uniform(0.15, 0.35, st.size), C.VEGETATION)
        if sc.env == "rural":  # guard rails near the road, bushes and forest edges further out
            for a, b in _stations(rng, 0.0, L, (40.0, 200.0), (20.0, 150.0)):
                ss = np.linspace(a, b, max(2, int((b - a) / 4) + 1))
                gx, gy, _ = road.pose(ss, side * (sc.half_width + 1.0))
                pb.polyline(gx, gy, C.GUARD_RAIL, two_sided=True)
            for a, b in _stations(rng, 0.0, L, (15.0, 80.0), (5.0, 40.0)):
                ss = np.linspace(a, b, max(2, int((b - a) / 4) + 1))
                d = sc.half_width + float(rng.uniform(3.0, 12.0))
                vx, vy, _ = road.pose(ss, side * d)
                pb.polyline(vx, vy, C.VEGETATION, two_sided=True)
        elif sc.env == "arterial" and side > 0:  # median guard rail between the directions
            for a, b in _stations(rng, 0.0, L, (40.0, 150.0), (30.0, 120.0)):
                if _free(a, b, blocked[-1]) and _free(a, b, blocked[1]):
                    ss = np.linspace(a, b, max(2, int((b - a) / 4) + 1))
                    gx, gy, _ = road.pose(ss, 0.0)
                    pb.polyline(gx, gy, C.GUARD_RAIL, two_sided=True)
    prims = pb.build()
    cx = np.where(prims.radius > 0, prims.ax, 0.5 * (prims.ax + prims.bx))
    cy = np.where(prims.radius > 0, prims.ay, 0.5 * (prims.ay + prims.by))
    half = np.where(prims.radius > 0, prims.radius, 0.5 * np.hypot(prims.bx - prims.ax, prims.by - prims.ay))
    parked = np.array(pb.parked, dtype=float).reshape(-1, 6)
    return StaticWorld(prims, cx, cy, half, inter, pb.n_objects, parked)


def _box(pb: PrimitiveBuilder, road: Path, s: float, d: float, length: float, width: float, material: int) -> None:
    """A parked vehicle: a rectangle aligned with the road at station s, offset d."""
    x, y, h = road.pose(np.array([s]), d)
    h = float(h[0]) + (np.pi if pb.rng.random() < 0.5 else 0.0)
    cx, cy = box_corners(float(x[0]), float(y[0]), h, length, width)
    pb.polyline(cx, cy, material, two_sided=False, closed=True)
    pb.parked.append((float(x[0]), float(y[0]), h, length, width, material))


def box_corners(x, y, heading, length, width):
    """Corners (front-right, front-left, rear-left, rear-right), counter-clockwise.

    Broadcasts over arrays; returns two arrays of shape (..., 4).
    """
    lx = np.array([0.5, 0.5, -0.5, -0.5]) * np.asarray(length)[..., None]
    ly = np.array([-0.5, 0.5, 0.5, -0.5]) * np.asarray(width)[..., None]
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    return np.asarray(x)[..., None] + c * lx - s * ly, np.asarray(y)[..., None] + s * lx + c * ly

"""Floor plans: typed rectangular rooms that tile a footprint, and doorways connecting them.

Pure 2-D geometry in metres, world frame (X right, Y up on the plan). Rooms are rectangles on
the walls' centre lines; the geometry builder (`house.py`) gives the walls their thickness.
Every draw comes from the one `numpy.random.Generator` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


class FloorPlanError(ValueError):
    """The requested house parameters cannot be satisfied."""


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle [x0, x1] x [y0, y1] on wall centre lines, metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def w(self) -> float:
        return self.x1 - self.x0

    @property
    def h(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.w * self.h


@dataclass(frozen=True)
class PlanRoom:
    name: str
    room_type: str
    rect: Rect


@dataclass(frozen=True)
class PlanDoor:
    """A doorway on the shared wall of two rooms (``b=None``: the front door to outside).

    ``axis`` is the direction the wall runs ("x": a wall at constant y)."""

    a: str
    b: str | None
    center: tuple[float, float]
    width: float
    axis: str


@dataclass
class FloorPlan:
    footprint: Rect
    rooms: list[PlanRoom]
    doors: list[PlanDoor] = field(default_factory=list)

    def room(self, name: str) -> PlanRoom:
        return next(r for r in self.rooms if r.name == name)

    @property
    def area(self) -> float:
        return float(sum(r.rect.area for r in self.rooms))


@dataclass(frozen=True)
class FloorPlanParams:
    """Named parameters of the plan generator. Sizes in metres, areas in m^2.

    Defaults span one floor of a Gibson scene: 50-300 m^2 (median ~120) with 3-10 rooms.
    """

    area_range: tuple[float, float] = (50.0, 300.0)
    area_median: float = 120.0
    area_sigma: float = 0.45  # of log(area)
    rooms_per_m2: float = 1.0 / 24.0
    num_rooms_range: tuple[int, int] = (3, 10)
    aspect_range: tuple[float, float] = (1.0, 1.9)
    min_room_side: float = 2.2
    corridor_prob: float = 0.45
    corridor_width: tuple[float, float] = (1.2, 1.6)
    cut_corner_prob: float = 0.3
    door_width: tuple[float, float] = (0.8, 1.0)
    door_margin: float = 0.25  # from a door jamb to the nearest wall corner
    extra_door_prob: float = 0.3  # doors beyond the spanning tree (loops in the plan)

    def __post_init__(self) -> None:
        lo, hi = self.area_range
        if not 0 < lo <= hi:
            raise FloorPlanError(f"area_range must satisfy 0 < min <= max, got {self.area_range}")
        rlo, rhi = self.num_rooms_range
        if not 1 <= rlo <= rhi:
            raise FloorPlanError(f"num_rooms_range must satisfy 1 <= min <= max, got "
                                 f"{self.num_rooms_range}")
        if rhi * self.min_room_side ** 2 * 1.2 > hi:
            raise FloorPlanError(
                f"{rhi} rooms of at least {self.min_room_side} m a side need about "
                f"{rhi * self.min_room_side ** 2 * 1.2:.0f} m^2, more than area_range max {hi}; "
                "raise the area or lower num_rooms_range / min_room_side")
        if self.door_width[0] + 2 * self.door_margin > self.min_room_side:
            raise FloorPlanError("min_room_side is too small to fit a door; raise it")


def _split(rect: Rect, along_x: bool, frac: float) -> tuple[Rect, Rect]:
    if along_x:  # cut with a vertical line x = const
        x = rect.x0 + frac * rect.w
        return Rect(rect.x0, rect.y0, x, rect.y1), Rect(x, rect.y0, rect.x1, rect.y1)
    y = rect.y0 + frac * rect.h
    return Rect(rect.x0, rect.y0, rect.x1, y), Rect(rect.x0, y, rect.x1, rect.y1)


def _snap(v: float, step: float = 0.05) -> float:
    return round(round(v / step) * step, 4)


def _bsp(rng: np.random.Generator, region: Rect, n: int, min_side: float) -> list[Rect]:
    """Split ``region`` into ``n`` rectangles, largest first, each side >= min_side."""
    rects = [region]
    while len(rects) < n:
        order = sorted(range(len(rects)), key=lambda i: -rects[i].area)
        for i in order:
            r = rects[i]
            along_x = r.w >= r.h if rng.random() < 0.8 else r.w < r.h
            side = r.w if along_x else r.h
            if side < 2 * min_side:
                along_x = not along_x
                side = r.w if along_x else r.h
                if side < 2 * min_side:
                    continue
            lo, hi = min_side / side, 1.0 - min_side / side
            frac = float(np.clip(rng.uniform(0.35, 0.65), lo, hi))
            cut = _snap((r.x0 if along_x else r.y0) + frac * side) - (r.x0 if along_x else r.y0)
            a, b = _split(r, along_x, cut / side)
            rects[i:i + 1] = [a, b]
            break
        else:
            raise FloorPlanError(f"cannot split the footprint into {n} rooms of at least "
                                 f"{min_side} m a side")
    return rects


def _strip(rng: np.random.Generator, region: Rect, n: int, min_side: float,
           along_x: bool) -> list[Rect]:
    """Cut ``region`` into ``n`` side-by-side rooms along one axis."""
    length = region.w if along_x else region.h
    if n * min_side > length:
        raise FloorPlanError("strip too short")
    w = rng.dirichlet(np.full(n, 4.0)) * (length - n * min_side) + min_side
    edges = np.concatenate([[0.0], np.cumsum(w)])
    edges = [_snap(e) for e in edges[:-1]] + [length]
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=False):
        if along_x:
            out.append(Rect(region.x0 + a, region.y0, region.x0 + b, region.y1))
        else:
            out.append(Rect(region.x0, region.y0 + a, region.x1, region.y0 + b))
    return out


def _corridor_layout(rng: np.random.Generator, fp: Rect, n: int, p: FloorPlanParams
                     ) -> tuple[list[Rect], Rect]:
    """A corridor strip along the footprint's long axis with rooms on both sides."""
    along_x = fp.w >= fp.h
    short = fp.h if along_x else fp.w
    cw = _snap(rng.uniform(*p.corridor_width))
    side_room = short - cw
    if side_room < 2 * p.min_room_side + 1.0:
        raise FloorPlanError("too narrow for a corridor")
    off = _snap(rng.uniform(p.min_room_side + 0.5, side_room - p.min_room_side - 0.5))
    if along_x:
        below = Rect(fp.x0, fp.y0, fp.x1, fp.y0 + off)
        corr = Rect(fp.x0, fp.y0 + off, fp.x1, fp.y0 + off + cw)
        above = Rect(fp.x0, fp.y0 + off + cw, fp.x1, fp.y1)
    else:
        below = Rect(fp.x0, fp.y0, fp.x0 + off, fp.y1)
        corr = Rect(fp.x0 + off, fp.y0, fp.x0 + off + cw, fp.y1)
        above = Rect(fp.x0 + off + cw, fp.y0, fp.x1, fp.y1)
    n_side = n - 1
    n_below = max(1, int(round(n_side * below.area / (below.area + above.area))))
    n_above = max(1, n_side - n_below)
    rooms = (_strip(rng, below, n_below, p.min_room_side, along_x)
             + _strip(rng, above, n_above, p.min_room_side, along_x))
    return rooms, corr


def _shared_edge(a: Rect, b: Rect, eps: float = 1e-6) -> tuple[str, float, float, float] | None:
    """The wall segment two rooms share: (axis, const, lo, hi) or None."""
    for x_a, x_b in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(x_a - x_b) < eps:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > eps:
                return "y", x_a, lo, hi
    for y_a, y_b in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(y_a - y_b) < eps:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > eps:
                return "x", y_a, lo, hi
    return None


def _door_on(rng: np.random.Generator, a: str, b: str | None, edge: tuple[str, float, float, float],
             p: FloorPlanParams) -> PlanDoor | None:
    axis, const, lo, hi = edge
    width = _snap(rng.uniform(*p.door_width), 0.01)
    free = (hi - lo) - width - 2 * p.door_margin
    if free < 0:
        return None
    c = lo + p.door_margin + width / 2 + rng.uniform(0, free)
    center = (c, const) if axis == "x" else (const, c)
    return PlanDoor(a, b, (round(center[0], 3), round(center[1], 3)), width, axis)


ROOM_TYPE_ORDER = ("living_room", "kitchen", "bedroom", "bathroom", "bedroom", "office",
                   "bedroom", "dining_room", "bathroom", "bedroom", "office")


def _assign_types(rng: np.random.Generator, rects: list[Rect]) -> list[str]:
    """Largest room living room; smallest bathroom; then kitchen, bedrooms, ..."""
    n = len(rects)
    order = sorted(range(n), key=lambda i: -rects[i].area)
    types = [""] * n
    types[order[0]] = "living_room"
    if n >= 2:
        types[order[-1]] = "bathroom"
    rest = order[1:-1]
    wanted = ["kitchen", "bedroom", "bedroom", "office", "bathroom", "bedroom", "dining_room",
              "bedroom", "office"]
    if n == 3:
        wanted = ["bedroom"]
    rng.shuffle(rest)
    for i, t in zip(rest, wanted, strict=False):
        types[i] = t
    for i in rest:
        types[i] = types[i] or "bedroom"
    return types


def _connect(rng: np.random.Generator, rooms: list[PlanRoom], p: FloorPlanParams
             ) -> list[PlanDoor]:
    """Doors along a random spanning tree of the adjacency graph (corridors preferred), plus
    a few extra doors; raises if the plan cannot be connected."""
    names = [r.name for r in rooms]
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            e = _shared_edge(rooms[i].rect, rooms[j].rect)
            if e and e[3] - e[2] >= p.door_width[1] + 2 * p.door_margin:
                pref = 0.0 if "corridor" in (rooms[i].room_type, rooms[j].room_type) else 1.0
                bath = 1.0 if "bathroom" in (rooms[i].room_type, rooms[j].room_type) else 0.0
                edges.append((pref + bath + rng.random(), i, j, e))
    edges.sort(key=lambda t: t[0])
    parent = list(range(len(rooms)))

    def find(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    doors, degree = [], [0] * len(rooms)
    for _, i, j, e in edges:
        ri, rj = find(i), find(j)
        bathroom = "bathroom" in (rooms[i].room_type, rooms[j].room_type)
        if ri != rj:
            parent[ri] = rj
        elif bathroom or rng.random() > p.extra_door_prob:
            continue
        if bathroom and (degree[i] and rooms[i].room_type == "bathroom"
                         or degree[j] and rooms[j].room_type == "bathroom"):
            if ri == rj:
                continue
        door = _door_on(rng, names[i], names[j], e, p)
        if door is not None:
            doors.append(door)
            degree[i] += 1
            degree[j] += 1
    if len({find(k) for k in range(len(rooms))}) != 1:
        raise FloorPlanError("rooms cannot all be connected by doorways")
    return doors


def _cut_corner(rng: np.random.Generator, rects: list[Rect], fp: Rect) -> list[Rect]:
    """Drop one corner room (not the largest) to make an L-shaped footprint, if the rest
    stays one connected piece."""
    corners = [i for i, r in enumerate(rects)
               if (abs(r.x0 - fp.x0) < 1e-6 or abs(r.x1 - fp.x1) < 1e-6)
               and (abs(r.y0 - fp.y0) < 1e-6 or abs(r.y1 - fp.y1) < 1e-6)
               and r.area < 0.25 * fp.area]
    if not corners:
        return rects
    drop = corners[int(rng.integers(len(corners)))]
    return [r for k, r in enumerate(rects) if k != drop]


def generate_floor_plan(rng: np.random.Generator, params: FloorPlanParams | None = None
                        ) -> FloorPlan:
    """Draw a floor plan: footprint area and shape, rooms, types and doorways.

    Returns a :class:`FloorPlan` whose rooms tile the footprint (minus a cut corner for
    L-shaped houses) and whose doorways connect every room. Raises :class:`FloorPlanError`
    when the parameters cannot be met after several attempts.
    """
    p = params or FloorPlanParams()
    last: Exception | None = None
    for _ in range(30):
        try:
            return _try_plan(rng, p)
        except FloorPlanError as e:
            last = e
    raise FloorPlanError(f"could not build a floor plan with {p}: {last}")


def _try_plan(rng: np.random.Generator, p: FloorPlanParams) -> FloorPlan:
    lo, hi = p.area_range
    area = float(np.clip(math.exp(rng.normal(math.log(p.area_median), p.area_sigma)), lo, hi))
    n = int(np.clip(round(area * p.rooms_per_m2 + rng.normal(0, 0.8)), *p.num_rooms_range))
    n = max(n, p.num_rooms_range[0])
    aspect = rng.uniform(*p.aspect_range)
    cut = n >= 5 and rng.random() < p.cut_corner_prob
    fp_area = area * (1.18 if cut else 1.0)
    w, h = math.sqrt(fp_area * aspect), math.sqrt(fp_area / aspect)
    if rng.random() < 0.5:
        w, h = h, w
    fp = Rect(0.0, 0.0, _snap(w), _snap(h))
    n_total = n + (1 if cut else 0)
    corridor = None
    if n_total >= 5 and rng.random() < p.corridor_prob:
        try:
            rects, corridor = _corridor_layout(rng, fp, n_total, p)
        except FloorPlanError:
            rects = _bsp(rng, fp, n_total, p.min_room_side)
    else:
        rects = _bsp(rng, fp, n_total, p.min_room_side)
    if cut:
        rects = _cut_corner(rng, rects, fp)
    types = _assign_types(rng, rects)
    rooms = [PlanRoom(f"{t}_{k}", t, r) for k, (t, r) in enumerate(zip(types, rects, strict=False))]
    if corridor is not None:
        rooms.append(PlanRoom(f"corridor_{len(rooms)}", "corridor", corridor))
    doors = _connect(rng, rooms, p)
    return FloorPlan(fp, rooms, doors)

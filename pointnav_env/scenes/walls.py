"""Wall layout of a floor plan: the union of room edges split into pieces with one room on
each side, doorways cut out, thickness by kind (interior / exterior).

Pure 2-D bookkeeping in metres; `house.py` turns the pieces into meshes.
"""

from __future__ import annotations

from dataclasses import dataclass

from pointnav_env.scenes.floorplan import FloorPlan, PlanDoor

EPS = 1e-6


@dataclass(frozen=True)
class WallPiece:
    """A straight wall piece on a centre line.

    ``axis="x"``: the wall runs along X at ``y = const`` from ``lo`` to ``hi``;
    ``axis="y"``: along Y at ``x = const``. ``left`` / ``right`` name the rooms on the
    -normal / +normal side (for axis "x": below (-Y) / above (+Y); for axis "y": -X / +X),
    ``None`` for outside."""

    axis: str
    const: float
    lo: float
    hi: float
    side_neg: str | None
    side_pos: str | None
    thickness: float

    @property
    def exterior(self) -> bool:
        return self.side_neg is None or self.side_pos is None

    @property
    def length(self) -> float:
        return self.hi - self.lo


def _room_at(plan: FloorPlan, x: float, y: float) -> str | None:
    for r in plan.rooms:
        if r.rect.x0 - EPS < x < r.rect.x1 + EPS and r.rect.y0 - EPS < y < r.rect.y1 + EPS:
            return r.name
    return None


def _lines(plan: FloorPlan, axis: str) -> dict[float, list[float]]:
    """Breakpoints along every wall line of one orientation."""
    lines: dict[float, set[float]] = {}
    for r in plan.rooms:
        q = r.rect
        consts = (q.y0, q.y1) if axis == "x" else (q.x0, q.x1)
        span = (q.x0, q.x1) if axis == "x" else (q.y0, q.y1)
        for c in consts:
            key = round(c, 4)
            lines.setdefault(key, set()).update(round(s, 4) for s in span)
    # breakpoints of the other orientation's rooms that touch this line
    for key, pts in lines.items():
        for r in plan.rooms:
            q = r.rect
            lo, hi = (q.y0, q.y1) if axis == "x" else (q.x0, q.x1)
            if lo - EPS <= key <= hi + EPS:
                pts.update(round(s, 4) for s in ((q.x0, q.x1) if axis == "x" else (q.y0, q.y1)))
    return {k: sorted(v) for k, v in lines.items()}


def wall_pieces(plan: FloorPlan, interior_t: float, exterior_t: float) -> list[WallPiece]:
    """All wall pieces of ``plan`` (before doors are cut)."""
    pieces: list[WallPiece] = []
    probe = 1e-3
    for axis in ("x", "y"):
        for const, pts in _lines(plan, axis).items():
            for a, b in zip(pts[:-1], pts[1:], strict=False):
                m = 0.5 * (a + b)
                if axis == "x":
                    neg, pos = _room_at(plan, m, const - probe), _room_at(plan, m, const + probe)
                else:
                    neg, pos = _room_at(plan, const - probe, m), _room_at(plan, const + probe, m)
                if neg == pos:  # both outside, or inside one room (no wall here)
                    continue
                t = exterior_t if neg is None or pos is None else interior_t
                pieces.append(WallPiece(axis, const, a, b, neg, pos, t))
    return _merge_collinear(pieces)


def _merge_collinear(pieces: list[WallPiece]) -> list[WallPiece]:
    """Join consecutive pieces on one line that separate the same two rooms."""
    pieces = sorted(pieces, key=lambda p: (p.axis, p.const, p.lo))
    out: list[WallPiece] = []
    for p in pieces:
        q = out[-1] if out else None
        if (q and q.axis == p.axis and abs(q.const - p.const) < EPS and abs(q.hi - p.lo) < EPS
                and (q.side_neg, q.side_pos) == (p.side_neg, p.side_pos)):
            out[-1] = WallPiece(q.axis, q.const, q.lo, p.hi, q.side_neg, q.side_pos, q.thickness)
        else:
            out.append(p)
    return out


def door_on_piece(piece: WallPiece, door: PlanDoor) -> bool:
    c_along = door.center[0] if piece.axis == "x" else door.center[1]
    c_const = door.center[1] if piece.axis == "x" else door.center[0]
    return (door.axis == piece.axis and abs(c_const - piece.const) < 1e-3
            and piece.lo - EPS <= c_along - door.width / 2
            and c_along + door.width / 2 <= piece.hi + EPS)


def cut_doors(piece: WallPiece, doors: list[PlanDoor]) -> tuple[list[tuple[float, float]],
                                                               list[PlanDoor]]:
    """Solid intervals of ``piece`` left after cutting its doorways, and those doorways."""
    mine = sorted((d for d in doors if door_on_piece(piece, d)),
                  key=lambda d: d.center[0] if piece.axis == "x" else d.center[1])
    solid, start = [], piece.lo
    for d in mine:
        c = d.center[0] if piece.axis == "x" else d.center[1]
        if c - d.width / 2 > start + EPS:
            solid.append((start, c - d.width / 2))
        start = c + d.width / 2
    if piece.hi > start + EPS:
        solid.append((start, piece.hi))
    return solid, mine


def perpendicular_thickness(pieces: list[WallPiece], axis: str, x: float, y: float) -> float:
    """Thickest wall of the other orientation passing through point (x, y), 0 if none."""
    best = 0.0
    for p in pieces:
        if p.axis == axis:
            continue
        along, const = (x, y) if p.axis == "x" else (y, x)
        if abs(const - p.const) < 1e-3 and p.lo - 1e-3 <= along <= p.hi + 1e-3:
            best = max(best, p.thickness)
    return best

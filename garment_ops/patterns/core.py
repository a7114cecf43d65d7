"""The vocabulary of a sewing pattern: edges, panels, interfaces, stitches.

Coordinates are centimetres in a panel's own 2D frame. The frame convention of
the whole project: a panel's frame is the frontal layout of where it is worn.
For a *front* panel (u, v) = (x, z) of the body (x to the model's left, z up
from the floor); for a *back* panel (u, v) = (-x, z), i.e. the panel seen from
behind. Every outline is counter-clockwise in its own frame, so triangles built
inside it have outward normals when the panel is worn.

Edges are plain values: a named polyline. A panel is a closed loop of edges,
each starting where the previous one ends. An :class:`Interface` names one edge
of one panel as stitchable; a :class:`Stitch` joins two interfaces. Two panels
sewn along a seam traverse it in opposite directions (both are
counter-clockwise), so side ``b`` of a stitch is read in reverse loop order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from garment_ops.errors import GarmentError


# --------------------------------------------------------------------------- geometry


def polyline_length(points: np.ndarray) -> float:
    """Length of a polyline. ``points``: (k, 2) cm."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` equal arc-length segments along a polyline: (n + 1, 2), endpoints kept."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n + 1)
    out = np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)
    out[0], out[-1] = points[0], points[-1]
    return out


def bezier(p0, p1, p2, p3, k: int = 64) -> np.ndarray:
    """Cubic Bezier curve sampled densely: (k + 1, 2)."""
    t = np.linspace(0.0, 1.0, k + 1)[:, None]
    p0, p1, p2, p3 = (np.asarray(p, dtype=np.float64) for p in (p0, p1, p2, p3))
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3


def line(p0, p1, k: int = 1) -> np.ndarray:
    """Straight segment as a polyline of ``k`` pieces: (k + 1, 2)."""
    t = np.linspace(0.0, 1.0, k + 1)[:, None]
    return (1 - t) * np.asarray(p0, dtype=np.float64) + t * np.asarray(p1, dtype=np.float64)


def chain(*pieces: np.ndarray) -> np.ndarray:
    """Concatenate polylines that share their joining points."""
    out = [np.asarray(pieces[0], dtype=np.float64)]
    for p in pieces[1:]:
        p = np.asarray(p, dtype=np.float64)
        if np.linalg.norm(out[-1][-1] - p[0]) > 1e-6:
            raise ValueError("polyline pieces do not join")
        out.append(p[1:])
    return np.concatenate(out, axis=0)


def signed_area(loop: np.ndarray) -> float:
    """Shoelace area of a closed polygon (k, 2); positive when counter-clockwise."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _segments_cross(p: np.ndarray, q: np.ndarray) -> bool:
    """Whether any two non-adjacent segments of closed polygon ``p`` (k, 2) intersect.

    ``q`` is ``np.roll(p, -1)``. O(k^2) vectorised; k is a few hundred at most.
    """
    k = len(p)
    a, b = p[:, None, :], q[:, None, :]
    c, d = p[None, :, :], q[None, :, :]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    hit = (o1 * o2 < 0) & (o3 * o4 < 0)
    i, j = np.indices((k, k))
    adjacent = (np.abs(i - j) <= 1) | (np.abs(i - j) == k - 1)
    return bool(np.any(hit & ~adjacent))


def is_simple(loop: np.ndarray) -> bool:
    """A closed polygon (k, 2) without self-intersections or repeated points."""
    if len(loop) < 3:
        return False
    d = np.linalg.norm(loop - np.roll(loop, -1, axis=0), axis=1)
    if np.any(d < 1e-9):
        return False
    return not _segments_cross(loop, np.roll(loop, -1, axis=0))


def slice_width(loop: np.ndarray, v: float, u0: float = 0.0) -> float:
    """Width of a polygon along the horizontal line at height ``v``.

    Returns the length of the interval of the line inside the polygon that
    contains ``u = u0`` (the centre line of a torso panel), or 0 when the line
    misses it. ``loop``: (k, 2) cm.
    """
    p, q = loop, np.roll(loop, -1, axis=0)
    lo, hi = np.minimum(p[:, 1], q[:, 1]), np.maximum(p[:, 1], q[:, 1])
    m = (lo <= v) & (hi > v) & (hi > lo)
    if not np.any(m):
        return 0.0
    t = (v - p[m, 1]) / (q[m, 1] - p[m, 1])
    xs = np.sort(p[m, 0] + t * (q[m, 0] - p[m, 0]))
    for a, b in zip(xs[0::2], xs[1::2]):
        if a <= u0 <= b:
            return float(b - a)
    return 0.0


# --------------------------------------------------------------------------- vocabulary


@dataclass(frozen=True)
class Edge:
    """A named polyline of a panel outline. ``points``: (k, 2) cm, k >= 2."""

    name: str
    points: np.ndarray = field(repr=False)

    @property
    def length(self) -> float:
        return polyline_length(self.points)

    @property
    def start(self) -> np.ndarray:
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]


@dataclass(frozen=True)
class Panel:
    """A flat piece of cloth: a closed counter-clockwise loop of edges.

    ``side`` is "front" or "back" (which frame the coordinates are in);
    ``role`` says where it is worn: "torso", "band", "sleeve_left" or
    "sleeve_right"; ``grain_deg`` is the direction of the warp (lengthwise
    grain) in the panel frame, in degrees from the +u axis.
    """

    name: str
    side: str
    role: str
    edges: tuple[Edge, ...]
    grain_deg: float = 90.0
    guides: tuple[tuple[str, str, str, str], ...] = ()
    """Straight inner lines of the template mesh between two outline corners,
    each corner named as (edge name, "start" | "end"). They split a panel whose
    shape changes a lot with its parameters (a kimono's sleeve and body) into
    parts that are each mapped on their own; they are not seams."""

    def guide_points(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        ea, wa, eb, wb = self.guides[i]
        pa = self.edge(ea).start if wa == "start" else self.edge(ea).end
        pb = self.edge(eb).start if wb == "start" else self.edge(eb).end
        return pa, pb

    def edge(self, name: str) -> Edge:
        for e in self.edges:
            if e.name == name:
                return e
        raise KeyError(f"panel {self.name!r} has no edge {name!r}")

    def edge_index(self, name: str) -> int:
        for i, e in enumerate(self.edges):
            if e.name == name:
                return i
        raise KeyError(f"panel {self.name!r} has no edge {name!r}")

    def outline(self) -> np.ndarray:
        """The dense outline (k, 2) cm, each corner once."""
        return np.concatenate([e.points[:-1] for e in self.edges], axis=0)

    @property
    def area(self) -> float:
        """Area in cm^2 (positive for a valid counter-clockwise panel)."""
        return signed_area(self.outline())


@dataclass(frozen=True)
class Interface:
    """A stitchable boundary: one named edge of one panel."""

    panel: str
    edge: str


@dataclass(frozen=True)
class Stitch:
    """A seam joining interface ``a`` to interface ``b``.

    ``gather`` > 1 means side ``a`` is longer and is gathered into ``b`` by that
    ratio (len(a) = gather * len(b)); 1.0 is a plain seam of equal lengths.
    """

    name: str
    a: Interface
    b: Interface
    gather: float = 1.0


@dataclass(frozen=True)
class Pattern:
    """A complete sewing pattern of one garment."""

    garment_type: str
    panels: tuple[Panel, ...]
    stitches: tuple[Stitch, ...]

    def panel(self, name: str) -> Panel:
        for p in self.panels:
            if p.name == name:
                return p
        raise KeyError(f"pattern has no panel {name!r}")

    def stitch_length(self, iface: Interface) -> float:
        return self.panel(iface.panel).edge(iface.edge).length

    def check(self, tol: float = 0.005) -> None:
        """Raise :class:`GarmentError` unless every panel is a simple
        counter-clockwise polygon with positive area, consecutive edges join,
        and every stitch's sides have lengths in the declared ratio within ``tol``."""
        for p in self.panels:
            for e0, e1 in zip(p.edges, p.edges[1:] + p.edges[:1]):
                if np.linalg.norm(e0.end - e1.start) > 1e-6:
                    raise GarmentError(f"panel {p.name}: edge {e0.name} does not join {e1.name}")
            loop = p.outline()
            if not np.all(np.isfinite(loop)):
                raise GarmentError(f"panel {p.name}: outline is not finite")
            if p.area <= 0:
                raise GarmentError(f"panel {p.name}: outline is not counter-clockwise with positive area")
            if not is_simple(loop):
                raise GarmentError(f"panel {p.name}: outline intersects itself")
        for s in self.stitches:
            la, lb = self.stitch_length(s.a), self.stitch_length(s.b)
            if abs(la - s.gather * lb) > tol * s.gather * lb:
                raise GarmentError(
                    f"stitch {s.name}: {s.a.panel}.{s.a.edge} is {la:.2f} cm but "
                    f"{s.b.panel}.{s.b.edge} x gather {s.gather:.3f} is {s.gather * lb:.2f} cm"
                )


def mirror_u(points: np.ndarray) -> np.ndarray:
    """Mirror a polyline across u = 0: (k, 2) -> (k, 2)."""
    return points * np.array([-1.0, 1.0])


def symmetric_panel(
    name: str,
    side: str,
    role: str,
    bottom_half: tuple[str, np.ndarray],
    sides: list[tuple[str, np.ndarray]],
    top_half: tuple[str, np.ndarray],
    grain_deg: float = 90.0,
    guides: tuple[tuple[str, str, str, str], ...] = (),
) -> Panel:
    """A panel symmetric about u = 0, from its half at u >= 0.

    ``bottom_half`` and ``top_half`` are the right halves of the two edges that
    cross the centre line (from u = 0 outwards for the bottom one, from the
    outside to u = 0 for the top one); ``sides`` are the edges between them in
    counter-clockwise order. Side edges are named after the model's side they
    are on: on a front panel u > 0 is the model's left, on a back panel (seen
    from behind) the model's right; names get "_left" / "_right" appended.
    ``guides`` name side edges (without suffix) and are made for both halves.
    """
    pos, neg = ("left", "right") if side == "front" else ("right", "left")
    bname, bpts = bottom_half
    tname, tpts = top_half
    edges: list[Edge] = [Edge(bname, chain(mirror_u(bpts)[::-1], bpts))]
    edges += [Edge(f"{n}_{pos}", pts) for n, pts in sides]
    edges.append(Edge(tname, chain(tpts, mirror_u(tpts)[::-1])))
    edges += [Edge(f"{n}_{neg}", mirror_u(pts)[::-1]) for n, pts in reversed(sides)]
    # a mirrored edge runs backwards: its start is the mirror of the original's end
    flip = {"start": "end", "end": "start"}
    g = [(f"{a}_{pos}", wa, f"{b}_{pos}", wb) for a, wa, b, wb in guides]
    g += [(f"{a}_{neg}", flip[wa], f"{b}_{neg}", flip[wb]) for a, wa, b, wb in guides]
    return Panel(name, side, role, tuple(edges), grain_deg, tuple(g))

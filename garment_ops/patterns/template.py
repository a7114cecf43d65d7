"""One topology per garment type: a reference triangulation mapped onto each sample.

For each (garment type, resolution) a reference pattern (default parameters on
the reference body) is triangulated once: every edge gets a fixed number of
segments (shared by the two sides of a stitch), the interior is meshed with a
quality Delaunay triangulation (Shewchuk's Triangle, minimum angle 28 degrees,
no extra points on the boundary). A sample's mesh keeps those faces and that
vertex order: its boundary vertices are spaced at equal arc length along its
own edges, and its interior vertices are the solution of the mean-value
Laplace equation of the reference mesh with that boundary. Mean-value weights
reproduce the reference exactly, are positive, and keep the map smooth, so
vertex i lies at the same relative place on the same panel in every sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from garment_ops.errors import GarmentError

from .core import Pattern, resample

RESOLUTIONS = {"coarse": 5.0, "default": 2.4}
"""Target edge length in centimetres of each resolution preset."""

MIN_REFERENCE_ANGLE_DEG = 28.0


@dataclass(frozen=True)
class PanelTopology:
    """The fixed triangulation of one panel. Local vertex order: outline
    vertices in outline order (corner of edge 0 first), then the inner
    vertices of each guide line, then the free interior vertices."""

    name: str
    edge_names: tuple[str, ...]
    edge_counts: tuple[int, ...]
    guide_counts: tuple[int, ...]
    faces: np.ndarray = field(repr=False)  # (f, 3) local indices, CCW
    n_boundary: int
    n_guide: int
    n_interior: int
    _lu: object = field(repr=False, compare=False)  # factorised free block of the Laplacian
    _l_if: object = field(repr=False, compare=False)  # coupling free -> fixed vertices

    @property
    def n_vertices(self) -> int:
        return self.n_boundary + self.n_guide + self.n_interior

    def edge_local_ids(self, i: int) -> np.ndarray:
        """Local vertex ids along edge ``i`` in outline order, both ends included."""
        start = int(sum(self.edge_counts[:i]))
        ids = np.arange(start, start + self.edge_counts[i] + 1)
        return ids % self.n_boundary

    def fixed_points(self, pattern: Pattern) -> np.ndarray:
        """Outline and guide vertex positions in ``pattern``: (n_boundary + n_guide, 2) cm."""
        panel = pattern.panel(self.name)
        parts = [resample(e.points, n)[:-1] for e, n in zip(panel.edges, self.edge_counts)]
        for gi, n in enumerate(self.guide_counts):
            a, b = panel.guide_points(gi)
            parts.append(resample(np.stack([a, b]), n)[1:-1])
        return np.concatenate(parts, axis=0)

    def map(self, pattern: Pattern) -> np.ndarray:
        """Vertex positions of this panel in ``pattern``: (n_vertices, 2) cm."""
        xf = self.fixed_points(pattern)
        if self.n_interior == 0:
            return xf
        xi = self._lu.solve(-(self._l_if @ xf))
        return np.concatenate([xf, xi], axis=0)


@dataclass(frozen=True)
class Template:
    """The fixed topology of a garment type at one resolution."""

    garment_type: str
    resolution: str
    panels: tuple[PanelTopology, ...]
    offsets: tuple[int, ...]
    """Global index of each panel's first vertex."""
    faces: np.ndarray = field(repr=False)
    """(m, 3) int32 global vertex indices, CCW in the panel frame."""
    vertex_panel: np.ndarray = field(repr=False)
    """(n,) int32 panel index of each vertex."""
    uv_offsets_m: np.ndarray = field(repr=False)
    """(p, 2) metres: where each panel sits in UV space (same for every sample)."""
    layout_offsets_cm: np.ndarray = field(repr=False)
    """(p, 2) cm: where each panel sits in the flat layout of SVG/DXF exports."""

    @property
    def n_vertices(self) -> int:
        return int(self.vertex_panel.shape[0])

    def panel_index(self, name: str) -> int:
        for i, p in enumerate(self.panels):
            if p.name == name:
                return i
        raise KeyError(name)

    def edge_ids(self, panel: str, edge: str) -> np.ndarray:
        """Global vertex ids along a panel edge in outline order, ends included."""
        i = self.panel_index(panel)
        topo = self.panels[i]
        return topo.edge_local_ids(topo.edge_names.index(edge)) + self.offsets[i]

    def outline_ids(self, panel: str) -> np.ndarray:
        """Global ids of a panel's boundary vertices in CCW outline order."""
        i = self.panel_index(panel)
        return np.arange(self.panels[i].n_boundary) + self.offsets[i]

    def map(self, pattern: Pattern) -> np.ndarray:
        """Rest positions of all vertices of ``pattern``: (n, 2) float64 cm."""
        return np.concatenate([t.map(pattern) for t in self.panels], axis=0)

    def uv(self, rest_cm: np.ndarray) -> np.ndarray:
        """UVs at physical scale (1 unit = 1 m) from rest positions: (n, 2)."""
        return rest_cm / 100.0 + self.uv_offsets_m[self.vertex_panel]


def _mean_value_laplacian(x: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Mean-value weights: rows sum to zero, L @ x = 0 at interior vertices of
    the mesh that produced the weights. ``x``: (n, 2); ``faces``: (f, 3)."""
    n = len(x)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, l = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        eij, eil = x[j] - x[i], x[l] - x[i]
        nij, nil = np.linalg.norm(eij, axis=1), np.linalg.norm(eil, axis=1)
        cosang = np.clip(np.einsum("ij,ij->i", eij, eil) / (nij * nil), -1.0, 1.0)
        t = np.tan(0.5 * np.arccos(cosang))
        # the angle at i in this face contributes tan(a/2) to edges (i, j) and (i, l)
        rows += [i, i]
        cols += [j, l]
        vals += [t / nij, t / nil]
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    w = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    return w - sp.diags(np.asarray(w.sum(axis=1)).ravel())


def _triangulate(points: np.ndarray, segments: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Quality triangulation keeping the given points first and adding none on segments."""
    import triangle

    area = math.sqrt(3.0) / 4.0 * h * h
    out = triangle.triangulate({"vertices": points, "segments": segments}, f"pq{MIN_REFERENCE_ANGLE_DEG:g}a{area:.6f}YQ")
    v, f = out["vertices"], out["triangles"].astype(np.int64)
    if not np.allclose(v[: len(points)], points):
        raise RuntimeError("triangulation moved the fixed points")
    return v, f


def _edge_count(length: float, h: float) -> int:
    return max(2, int(round(length / h)))


def build_template(reference: Pattern, resolution: str) -> Template:
    """Triangulate a reference pattern at a resolution preset."""
    if resolution not in RESOLUTIONS:
        raise GarmentError(f"unknown resolution {resolution!r}; choose one of {', '.join(RESOLUTIONS)}")
    h = RESOLUTIONS[resolution]
    # a narrow panel (a waistband) is meshed finer so that its triangles stay well shaped
    h_panel = {p.name: min(h, max(1.0, 0.5 * min(e.length for e in p.edges))) for p in reference.panels}
    counts: dict[tuple[str, str], int] = {}
    for s in reference.stitches:
        la, lb = reference.stitch_length(s.a), reference.stitch_length(s.b)
        n = max(_edge_count(la, h_panel[s.a.panel]), _edge_count(lb, h_panel[s.b.panel]))
        counts[(s.a.panel, s.a.edge)] = counts[(s.b.panel, s.b.edge)] = n
    topos, offsets, faces, vpanel = [], [], [], []
    offset = 0
    for pi, panel in enumerate(reference.panels):
        hp = h_panel[panel.name]
        ec = tuple(counts.get((panel.name, e.name), _edge_count(e.length, hp)) for e in panel.edges)
        parts = [resample(e.points, n)[:-1] for e, n in zip(panel.edges, ec)]
        nb = sum(len(q) for q in parts)
        ring = np.arange(nb)
        segs = [np.stack([ring, (ring + 1) % nb], axis=1)]
        corner = {}
        for i, e in enumerate(panel.edges):
            corner[(e.name, "start")] = int(sum(ec[:i])) % nb
            corner[(e.name, "end")] = int(sum(ec[: i + 1])) % nb
        gc = []
        nxt = nb
        for gi, (ea, wa, eb, wb) in enumerate(panel.guides):
            a, b = panel.guide_points(gi)
            n = _edge_count(float(np.linalg.norm(b - a)), hp)
            gc.append(n)
            inner = resample(np.stack([a, b]), n)[1:-1]
            parts.append(inner)
            ids = [corner[(ea, wa)]] + list(range(nxt, nxt + len(inner))) + [corner[(eb, wb)]]
            segs.append(np.stack([ids[:-1], ids[1:]], axis=1))
            nxt += len(inner)
        fixed = np.concatenate(parts, axis=0)
        v, f = _triangulate(fixed, np.concatenate(segs), hp)
        nf = len(fixed)
        lap = _mean_value_laplacian(v, f).tocsr()
        l_ii = lap[nf:, nf:].tocsc()
        l_if = lap[nf:, :nf].tocsr()
        lu = spla.splu(l_ii) if l_ii.shape[0] else None
        topo = PanelTopology(
            panel.name, tuple(e.name for e in panel.edges), ec, tuple(gc), f.astype(np.int32),
            nb, nf - nb, len(v) - nf, lu, l_if,
        )
        topos.append(topo)
        offsets.append(offset)
        faces.append(f + offset)
        vpanel.append(np.full(len(v), pi, dtype=np.int32))
        offset += len(v)
    # a fixed flat layout: panels side by side with room to grow
    layout, cursor = [], 0.0
    for panel in reference.panels:
        o = panel.outline()
        lo, hi = o.min(axis=0), o.max(axis=0)
        w = hi[0] - lo[0]
        layout.append((cursor - lo[0] + 0.15 * w, -lo[1]))
        cursor += 1.3 * w + 5.0
    layout_cm = np.array(layout)
    return Template(
        reference.garment_type,
        resolution,
        tuple(topos),
        tuple(offsets),
        np.concatenate(faces).astype(np.int32),
        np.concatenate(vpanel),
        layout_cm / 100.0,
        layout_cm,
    )


def triangle_quality(rest: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed areas (cm^2) and minimum angles (degrees) of 2D triangles."""
    a, b, c = rest[faces[:, 0]], rest[faces[:, 1]], rest[faces[:, 2]]
    e0, e1 = b - a, c - a
    area = 0.5 * (e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0])
    angles = []
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        u, v = q - p, r - p
        cosang = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1) + 1e-300)
        angles.append(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))))
    return area, np.min(np.stack(angles, axis=1), axis=1)

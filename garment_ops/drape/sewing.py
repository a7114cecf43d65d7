"""Sewing a pattern: welding its stitched vertex pairs into one simulation mesh.

Pure numpy, no simulator. Every stitch pairs template vertex ``a[i]`` with
``b[i]``; a union-find over all pairs gives one simulation vertex per group of
sewn copies (:class:`SewnMesh`). Triangles keep their own panel-space rest shape,
so a welded vertex joins triangles of different panels (Style3D reads the rest
shape per triangle through ``panel_indices``). Seams whose copies lie far apart in
the frontal layout are sewn by springs during the simulation instead
(:data:`SPRING_SEAM_GAP_M`) and welded in the output (:func:`weld_output`).
Placing the sewn mesh round a body is :mod:`garment_ops.drape.placement`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garment_ops.errors import GarmentError


@dataclass(frozen=True)
class SewnMesh:
    """A pattern's template mesh with its seams welded.

    ``weld``: (n,) int, template vertex -> simulation vertex.
    ``rep``: (nw,) int, simulation vertex -> one template vertex of its group.
    ``faces``: (m, 3) int32, template faces in simulation indices.
    ``rest_m``: (n, 2) float64, panel-space rest positions, metres (per template vertex):
    the simulated rest shape, gathered edges pre-gathered (see :func:`pregather`).
    ``pattern_rest_m``: (n, 2) float64, the pattern's own rest positions, metres.
    ``template_faces``: (m, 3) int32, faces in template indices (index ``rest_m``).
    ``side``: (nw,) int8, -1 front only, +1 back only, 0 on a front-to-back seam.
    ``seam_pairs``: (p, 2) int, every stitched template pair (a, b).
    ``spring_pairs``: (s, 2) int, the template pairs of seams that do not meet in
    the frontal layout (a sleeve cap laid along the arm, its armhole on the
    bodice): they are not welded at build time but sewn during the simulation
    by zero-length springs, and welded in the output.
    ``out_weld``: (n,) int, template vertex -> output group (every stitch welded).
    """

    weld: np.ndarray
    rep: np.ndarray
    faces: np.ndarray
    rest_m: np.ndarray
    pattern_rest_m: np.ndarray
    template_faces: np.ndarray
    side: np.ndarray
    seam_pairs: np.ndarray
    spring_pairs: np.ndarray
    out_weld: np.ndarray
    spring_stitch: tuple = ()
    """Name of the stitch of each row of ``spring_pairs``."""

    @property
    def n_sim(self) -> int:
        return int(self.rep.shape[0])


def _find(parent: np.ndarray, i: int) -> int:
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:
        parent[i], i = root, parent[i]
    return root


def _groups(n: int, pairs: np.ndarray) -> np.ndarray:
    parent = np.arange(n)
    for a, b in pairs:
        ra, rb = _find(parent, int(a)), _find(parent, int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([_find(parent, i) for i in range(n)])


SPRING_SEAM_GAP_M = 0.6
"""A plain seam whose copies are further apart than this in the frontal layout
is sewn by springs during the simulation instead of welded at build time.

Measured on shirts (armholes up to 20 cm apart in the layout): welding at build
time, with the sleeves wrapped round the arm, gave clean drapes; sewing springs
stiff enough to stay explicit-stable (a fraction of m / dt^2) could not pull a
sleeve cap onto a dropped-shoulder armhole against the membrane stiffness and
left 5-7 cm gaps. So springs only take seams further apart (60 cm) than anything our
pattern layouts produce."""


def sew(sample) -> SewnMesh:
    """Weld the stitched vertex pairs of a pattern sample (see module docstring)."""
    mesh = sample.mesh
    rest = np.asarray(mesh.rest_cm, dtype=np.float64) / 100.0
    faces = np.asarray(mesh.faces, dtype=np.int64)
    n = rest.shape[0]
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= n:
        raise GarmentError("pattern mesh faces do not index its vertices")
    layout = np.asarray(sample.placement_cm(), dtype=np.float64)[:, [0, 2]] / 100.0
    pairs, springs, spring_names = [], [], []
    for st in sample.stitches:
        a = np.asarray(st.a, dtype=np.int64).reshape(-1)
        b = np.asarray(st.b, dtype=np.int64).reshape(-1)
        if a.shape != b.shape:
            raise GarmentError(f"stitch {st.name}: {a.size} vertices on side a, {b.size} on side b")
        if a.size and (a.min() < 0 or b.min() < 0 or max(a.max(), b.max()) >= n):
            raise GarmentError(f"stitch {st.name} indexes vertices that do not exist")
        ab = np.stack([a, b], axis=1)
        plain = float(getattr(st, "gather", 1.0)) <= 1.0 + 1e-6
        far = a.size and np.linalg.norm(layout[a] - layout[b], axis=1).max() > SPRING_SEAM_GAP_M
        if plain and far:
            springs.append(ab)
            spring_names += [st.name] * len(ab)
        else:
            pairs.append(ab)
    empty = np.zeros((0, 2), np.int64)
    pairs = np.concatenate(pairs, axis=0) if pairs else empty
    springs = np.concatenate(springs, axis=0) if springs else empty
    roots = _groups(n, pairs)
    uniq, weld = np.unique(roots, return_inverse=True)
    rep = uniq  # the smallest template index of each group is its root
    side_of_panel = np.array([-1 if p.side == "front" else 1 for p in sample.panels], dtype=np.int64)
    vside = side_of_panel[np.asarray(mesh.vertex_panel, dtype=np.int64)]
    lo = np.full(len(uniq), 2, np.int64)
    hi = np.full(len(uniq), -2, np.int64)
    np.minimum.at(lo, weld, vside)
    np.maximum.at(hi, weld, vside)
    side = np.where(lo == hi, lo, 0).astype(np.int8)
    return SewnMesh(
        weld=weld.astype(np.int64),
        rep=rep.astype(np.int64),
        faces=weld[faces].astype(np.int32),
        rest_m=pregather(sample, rest),
        pattern_rest_m=rest,
        template_faces=faces.astype(np.int32),
        side=side,
        seam_pairs=pairs,
        spring_pairs=springs,
        spring_stitch=tuple(spring_names),
        out_weld=np.unique(_groups(n, np.concatenate([pairs, springs])), return_inverse=True)[1],
    )


def pregather(sample, rest: np.ndarray, *, fade: float = 0.08) -> np.ndarray:
    """Rest shape with every gathered edge shrunk to the length of its partner.

    A seam with ``gather = g > 1`` sews a longer edge into a shorter one; real
    cloth takes up the excess in small folds. Style3D's membrane resists
    compression as much as stretch and a template mesh cannot resolve folds of a
    few millimetres, so the compressed edge would instead stretch its partner
    (a waistband) and let the garment slide. We model the gathers as a
    pre-gathered rest shape: near the gathered edge the panel's rest coordinate
    along the edge is scaled by 1/g, fading back to the pattern over ``fade``
    metres. ``rest``: (n, 2) metres; returns a new (n, 2) array.
    """
    out = rest.copy()
    vp = np.asarray(sample.mesh.vertex_panel, dtype=np.int64)
    for st in sample.stitches:
        g = float(getattr(st, "gather", 1.0))
        if g <= 1.0 + 1e-6:
            continue
        a = np.asarray(st.a, dtype=np.int64)
        pts = rest[a]
        direction = pts[-1] - pts[0]
        norm = np.linalg.norm(direction)
        if norm < 1e-9:
            continue
        direction /= norm
        centre = pts.mean(axis=0)
        idx = np.flatnonzero(vp == vp[a[0]])
        d = np.min(np.linalg.norm(rest[idx, None, :] - pts[None, :, :], axis=2), axis=1)
        scale = 1.0 - (1.0 - 1.0 / g) * np.exp(-d / fade)
        along = (rest[idx] - centre) @ direction
        out[idx] += ((scale - 1.0) * along)[:, None] * direction[None, :]
    return out


def weld_output(sewn: SewnMesh, q: np.ndarray) -> tuple[np.ndarray, float]:
    """Template-topology positions (n, 3) from simulation positions (nw, 3),
    every seam welded (spring-sewn copies go to their mean), and the largest
    distance between two spring-sewn copies before this weld (metres)."""
    out = q[sewn.weld]
    gap = 0.0
    if len(sewn.spring_pairs):
        sp = sewn.spring_pairs
        gap = float(np.linalg.norm(out[sp[:, 0]] - out[sp[:, 1]], axis=1).max())
        ng = int(sewn.out_weld.max()) + 1
        acc = np.zeros((ng, 3))
        np.add.at(acc, sewn.out_weld, out)
        acc /= np.bincount(sewn.out_weld, minlength=ng)[:, None]
        out = acc[sewn.out_weld]
    return out, gap


def weld_all(sewn: SewnMesh) -> SewnMesh:
    """The same garment with every seam welded (spring-sewn ones too)."""
    weld = sewn.out_weld
    ng = int(weld.max()) + 1
    rep = np.full(ng, -1, np.int64)
    for i in range(len(weld) - 1, -1, -1):
        rep[weld[i]] = i
    tside = sewn.side[sewn.weld].astype(np.int64)
    lo = np.full(ng, 2, np.int64)
    hi = np.full(ng, -2, np.int64)
    np.minimum.at(lo, weld, tside)
    np.maximum.at(hi, weld, tside)
    side = np.where(lo == hi, lo, 0).astype(np.int8)
    return SewnMesh(
        weld=weld,
        rep=rep,
        faces=weld[sewn.template_faces].astype(np.int32),
        rest_m=sewn.rest_m,
        pattern_rest_m=sewn.pattern_rest_m,
        template_faces=sewn.template_faces,
        side=side,
        seam_pairs=np.concatenate([sewn.seam_pairs, sewn.spring_pairs]),
        spring_pairs=np.zeros((0, 2), np.int64),
        out_weld=weld,
        spring_stitch=(),
    )


SUPPORT_STITCHES = ("shoulder_left", "shoulder_right")
"""Stitches a garment without a waistband hangs from (shirt, kimono)."""


def support_vertices(sample, sewn: SewnMesh) -> np.ndarray:
    """(nw,) bool: the simulation vertices a garment hangs from, held in place
    during the soft drape phase (:class:`~garment_ops.drape.settings.DrapeSettings`).

    A skirt hangs from its waistband (every vertex of a panel with role
    ``band``); shirts and kimonos from their shoulder seams. A pattern with
    neither gets no support (the phase then runs unpinned)."""
    mask = np.zeros(sewn.n_sim, bool)
    vp = np.asarray(sample.mesh.vertex_panel)
    band = [i for i, p in enumerate(sample.panels) if getattr(p, "role", "") == "band"]
    if band:
        mask[sewn.weld[np.isin(vp, band)]] = True
        return mask
    for st in sample.stitches:
        if st.name in SUPPORT_STITCHES:
            mask[sewn.weld[np.asarray(st.a)]] = True
            mask[sewn.weld[np.asarray(st.b)]] = True
    return mask

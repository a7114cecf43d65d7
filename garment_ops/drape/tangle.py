"""Edge-face untangling only while the cloth is tangled.

Style3D's self-collision has three parts: vertex-face and edge-edge contacts
keep layers apart, and edge-face *untangling* (``Collision.stiff_ef``) pulls
apart cloth that already passes through itself: an edge piercing the inside of
a triangle it does not belong to. Untangling does nothing on cloth that is not
tangled, yet its broad phase and its kernel, run every solver iteration, were
over a quarter of a default skirt's drape.

:func:`count_crossings` finds the crossings the untangling acts on (an edge's
two ends on opposite sides of a triangle's plane, the crossing point inside the
triangle by more than :data:`INSIDE_MARGIN` of barycentric weight, the two not
sharing a vertex), with a BVH query of its own (``wp.Mesh`` over the cloth).
:class:`GatedUntangling` runs that test at the start of every phase
(:meth:`GatedUntangling.restart`) and then every
:attr:`~garment_ops.drape.settings.DrapeSettings.untangle_check_frames` frames
(the test costs about one untangling launch, a default frame has 3 x 5 of
them) until one finds a crossing. Untangling then runs in every frame until
:attr:`~garment_ops.drape.settings.DrapeSettings.untangle_release_tests` tests
in a row find none (once per model: cloth that crosses again after that
untangles in every frame of the model, as it did ungated).

Warp is imported by the functions; importing this module imports only numpy
and :mod:`~garment_ops.drape.settle`.
"""

from __future__ import annotations

from .settle import _BroadPhasePerFrame

INSIDE_MARGIN = 1.0e-2
"""Barycentric weight by which a crossing point must lie inside a triangle to
count (the untangling force ignores hits nearer a triangle's border)."""

_KERNEL = None


def _kernel():
    """The crossing-count kernel (made on first use)."""
    global _KERNEL
    if _KERNEL is not None:
        return _KERNEL
    import warp as wp

    @wp.kernel
    def crossing_kernel(
        mesh: wp.uint64,
        pos: wp.array(dtype=wp.vec3),
        tri: wp.array2d(dtype=int),
        edges: wp.array2d(dtype=int),
        margin: float,
        # outputs
        count: wp.array(dtype=int),
        edge_hits: wp.array(dtype=int),
    ):
        e = wp.tid()
        a = edges[e, 2]
        b = edges[e, 3]
        if a < 0 or b < 0:
            return
        pa = pos[a]
        pb = pos[b]
        if wp.length(pb - pa) < 5.0e-4:  # collapsed edge: untangling skips it too
            return
        hits = int(0)
        pad = wp.vec3(1.0e-6)
        query = wp.mesh_query_aabb(mesh, wp.min(pa, pb) - pad, wp.max(pa, pb) + pad)
        f = int(0)
        while wp.mesh_query_aabb_next(query, f):
            i = tri[f, 0]
            j = tri[f, 1]
            k = tri[f, 2]
            if i == a or i == b or j == a or j == b or k == a or k == b:
                continue
            x0 = pos[i]
            x1 = pos[j]
            x2 = pos[k]
            nrm = wp.cross(x1 - x0, x2 - x0)
            area2 = wp.length(nrm)
            if area2 < 1.0e-8:
                continue
            sa = wp.dot(nrm, pa - x0)
            sb = wp.dot(nrm, pb - x0)
            if sa * sb >= 0.0:
                continue  # both ends on one side of the plane
            t = sa / (sa - sb)
            h = pa + t * (pb - pa)
            # barycentric weights of h from the sub-triangle areas (signed along nrm)
            w0 = wp.dot(wp.cross(x1 - h, x2 - h), nrm) / (area2 * area2)
            w1 = wp.dot(wp.cross(x2 - h, x0 - h), nrm) / (area2 * area2)
            w2 = 1.0 - w0 - w1
            if w0 > margin and w1 > margin and w2 > margin:
                hits += 1
        if hits > 0:
            edge_hits[e] = hits
            wp.atomic_add(count, 0, hits)

    _KERNEL = crossing_kernel
    return _KERNEL


class TangleTest:
    """Counts the cloth's edge-face crossings of a model (positions as given)."""

    def __init__(self, model):
        import warp as wp

        self.model = model
        dev = model.device
        self.edges = model.edge_indices
        self.tri = model.tri_indices
        self.points = wp.clone(model.particle_q)
        self._indices = self.tri.flatten()
        self.mesh = wp.Mesh(points=self.points, indices=self._indices)
        self.count = wp.zeros(1, dtype=int, device=dev)
        self.edge_hits = wp.zeros(model.edge_count, dtype=int, device=dev)

    def __call__(self, particle_q) -> int:
        """Number of (edge, triangle) crossings at ``particle_q`` ((n,) wp.vec3, metres)."""
        import warp as wp

        wp.copy(self.points, particle_q)
        self.mesh.refit()
        self.count.zero_()
        self.edge_hits.zero_()
        wp.launch(_kernel(), dim=self.model.edge_count,
                  inputs=[self.mesh.id, self.points, self.tri, self.edges, INSIDE_MARGIN],
                  outputs=[self.count, self.edge_hits], device=self.model.device)
        return int(self.count.numpy()[0])


def count_crossings(model, particle_q) -> int:
    """Edge-face crossings of ``model``'s cloth at ``particle_q`` (a one-off :class:`TangleTest`)."""
    return TangleTest(model)(particle_q)


class GatedUntangling(_BroadPhasePerFrame):
    """Style3D's self-collision (broad phase once per frame, as
    :class:`~garment_ops.drape.settle._BroadPhasePerFrame`) with edge-face
    untangling on only for frames whose last tangle test found crossings.

    ``every``: frames between tests (1: every frame); the
    counters ``tests``, ``frames``, ``frames_untangling`` and ``last_crossings``
    say what it did."""

    def __init__(self, inner, model, every: int, release: int = 0):
        super().__init__(inner)
        self.stiff_ef_on = float(inner.stiff_ef)
        self.test = TangleTest(model)
        self.every = max(1, int(every))
        self.release = max(0, int(release))
        self.tests = self.frames = self.frames_untangling = 0
        self.last_crossings = 0
        self._since = self.every  # the first frame tests
        self.on = False  # untangling this frame
        self.released = False  # untangling stopped once after clean tests
        self._clean = 0
        self._decided = False

    @property
    def latched(self) -> bool:
        """On for good: no more tests in this model (crossed after the release, or no release)."""
        return self.on and (self.released or self.release == 0)

    def restart(self) -> None:
        """A phase begins (new material, new time step): test on the next frame."""
        self._since = self.every

    def decide(self, particle_q) -> bool:
        """This frame's untangling decision (the tangle test when due, read back on
        the host) at the frame's start positions ``particle_q``; True: untangling on.
        A caller whose steps are recorded and replayed (:mod:`~garment_ops.drape.replay`)
        takes it before the frame's first step, where a read-back is possible;
        otherwise :meth:`frame_begin` takes it.

        Off, a test every ``every`` frames until one finds crossings; on, tests go on
        and ``release`` clean ones in a row switch it off again, once per model; cloth
        that crosses after that release untangles in every frame of the model, as
        ungated (``latched``). ``release`` 0: on for good from the first crossing.
        (Switched off after every clean test, cloth that had only just come apart
        crossed again, and the switching kept shirts from settling: small.yaml's shirt
        #2 and studio.yaml's shirt #5 ended not_static after 300 frames, where ungated
        they settle in 106 / 174.)"""
        self.frames += 1
        if not self.latched and self._since >= self.every:
            n = self.last_crossings = self.test(particle_q)
            self.tests += 1
            self._since = 0
            if not self.on and n > 0:
                self.on, self._clean = True, 0
            elif self.on:
                self._clean = 0 if n > 0 else self._clean + 1
                if self._clean >= self.release:
                    self.on, self.released = False, True
        self._since += 1
        self._inner.stiff_ef = self.stiff_ef_on if self.on else 0.0
        self.frames_untangling += int(self.on)
        self._decided = True
        return self.on

    def frame_begin(self, particle_q, particle_qd, dt):
        if self.stale:
            if not self._decided:
                self.decide(particle_q)
            self._decided = False
        super().frame_begin(particle_q, particle_qd, dt)

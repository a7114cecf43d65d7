"""Solver steps recorded once and replayed: a drape frame that costs what its kernels cost.

A frame of a drape phase (``substeps`` solver steps, each with body collision,
the sewing springs before it and the hold kernel after it) is ~610 Warp
launches, and on the CPU most of a coarse frame's time is Python packing those
launches. Within a phase every step issues the same launches (same model,
solver, states, arrays and scalars), so :class:`Replay` records a step with
Warp's graph capture (CPU: Warp's API capture, replayed by a C++ loop; CUDA: a
CUDA graph) and launches the recording for the following steps. Both kinds of
capture record without running, so a recorded step is then launched like a
replayed one. The inputs that change from frame to frame live in persistent
Warp arrays the caller updates in place between steps (the sewing springs'
rest lengths); the held positions of the soft phase are constant within it.

A replayed step runs the same kernels with the same arguments in the same
order as a stepped one, so the drape is the same bit for bit. What differs
between the steps of a phase is a key of the recording:

- the first step of a frame runs the self-collision broad phase
  (:class:`~garment_ops.drape.settle._BroadPhasePerFrame`), the others do not:
  a ``variant`` argument;
- the states swap every step, so a step from (A, B) and one from (B, A) are two
  recordings, each kept with the pair it ends in. With 5 substeps a phase
  records 4 steps (the first step from either pair, the others from either)
  and replays every step after them;
- edge-face untangling on or off (:class:`~garment_ops.drape.tangle.GatedUntangling`
  decides it per frame from a tangle test read back on the host): the caller
  takes that decision before the frame (:func:`frame_gate`) and passes it in the
  variant, so each setting has its own recordings.

Style3D's PCG linear solve takes its dot products with a direct native call,
not a launch, which a CPU capture would not record: on the CPU they are put on
:func:`inner_kernel` launches (:func:`kernel_dots`), which sum in the same
order as the native routine (the same bits; the replay test checks the drape).
On CUDA the native routine is a stream kernel that a CUDA graph captures.

Plain stepping, with the same results, where recording is not possible
(:attr:`Replay.reason` says which): replay switched off
(``DrapeSettings.replay``); a Warp that cannot record and replay on the device
(probed once per device, :func:`capture_supported`); a solver without
Style3D's PCG step methods to put the dot products on; a capture already
running on the device (Warp does not nest captures).

Warp's CPU capture state is one per process, not per thread: while a step is
being recorded, a Warp launch on the CPU from another thread would be recorded
instead of run. Every caller of the Draper drapes in one thread of its own
process (the CLI, the dataset pipeline, the Ray tasks); a caller that runs
other Warp work in parallel threads must set ``DrapeSettings.replay`` False.

Like kernels.py this module imports Warp (it defines a kernel); the Draper
imports it when it drapes.
"""

from __future__ import annotations

import warp as wp


@wp.kernel
def inner_kernel(
    a: wp.array[wp.vec3],
    b: wp.array[wp.vec3],
    slot: int,
    # outputs
    out: wp.array[float],
):
    """``out[slot] = sum_i a[i] . b[i]`` in float32, one thread, the components
    summed in order i = 0.., x, y, z (as Warp's native host routine does, so the
    PCG solve gives the same bits). Launch with dim=1."""
    s = float(0.0)
    for i in range(a.shape[0]):
        x = a[i]
        y = b[i]
        s = s + x[0] * y[0]
        s = s + x[1] * y[1]
        s = s + x[2] * y[2]
    out[slot] = s


_PCG_NEEDS = ("step3_update_rTz", "step6_update_pTAp", "r", "z", "p", "Ap", "rTz", "pTAp")
_SUPPORTED: dict = {}
"""Device name -> whether a recorded frame replays there (probed once)."""


def capture_supported(device) -> bool:
    """Whether Warp records and replays on ``device`` (a Warp device): a memset
    recorded once must run again when the graph is launched."""
    device = wp.get_device(device)
    key = str(device)
    if key not in _SUPPORTED:
        ok = False
        if hasattr(wp, "capture_begin") and hasattr(wp, "capture_launch") and not device.is_capturing:
            try:
                a = wp.full(1, 1.0, dtype=float, device=device)
                wp.capture_begin(device)
                try:
                    a.zero_()
                finally:
                    g = wp.capture_end(device)
                a.fill_(1.0)
                wp.capture_launch(g)
                ok = float(a.numpy()[0]) == 0.0
            except (RuntimeError, NotImplementedError, TypeError, AttributeError):
                ok = False
        _SUPPORTED[key] = ok
    return _SUPPORTED[key]


def kernel_dots(solver) -> bool:
    """Put the dot products of ``solver``'s PCG solve (a SolverStyle3D) on
    :func:`inner_kernel` launches on the CPU (a CPU capture records launches,
    not the native call). Same bits as before. True when the solver's frames
    can be recorded: done (or already done), or on CUDA, where the native
    reduction is a stream kernel and needs nothing; False when the solver has no
    such PCG solve."""
    ls = getattr(solver, "linear_solver", None)
    if ls is None or not all(hasattr(ls, n) for n in _PCG_NEEDS):
        return False
    if getattr(ls, "_kernel_dots", False):
        return True
    device = ls.r.device
    if device.is_cpu:

        def step3_update_rTz(iter: int) -> None:
            wp.launch(inner_kernel, dim=1, inputs=[ls.r, ls.z, iter], outputs=[ls.rTz], device=device)

        def step6_update_pTAp(iter: int) -> None:
            wp.launch(inner_kernel, dim=1, inputs=[ls.p, ls.Ap, iter], outputs=[ls.pTAp], device=device)

        ls.step3_update_rTz = step3_update_rTz  # instance attributes: PcgSolver.solve calls these
        ls.step6_update_pTAp = step6_update_pTAp
    ls._kernel_dots = True
    return True


def frame_gate(solver, particle_q):
    """Take the host-side decisions of a frame before its steps are recorded or
    replayed, and return them as part of the recordings' key: the untangling
    switch of :class:`~garment_ops.drape.tangle.GatedUntangling` (its tangle test
    reads a count back, which a recorded step cannot; the switch decides which
    kernels a step launches). None for a solver without such decisions.
    ``particle_q``: the frame's start positions."""
    decide = getattr(getattr(solver, "collision", None), "decide", None)
    return None if decide is None else bool(decide(particle_q))


class Replay:
    """Record a phase's solver steps once and replay them (see the module docstring).

    ``run(work, s0, s1, *variant)`` runs one piece of a frame (one solver step with
    what goes around it): ``work(s0, s1, *variant)`` issues its Warp work (no host
    reads, no Python decisions that change from frame to frame other than through
    ``variant``) and returns the (current, spare) states after it. The first call
    for each (variant, s0, s1) is recorded and then launched; later calls launch
    the recording. Make one per phase (solver, states and contacts fixed) and
    :meth:`close` it at the end of the phase; ``recorded`` / ``replayed`` count
    the pieces."""

    def __init__(self, solver, *, enabled: bool = True):
        self.recorded = 0
        self.replayed = 0
        self._graphs: dict = {}
        self.device = None
        self.reason = None
        if not enabled:
            self.reason = "replay switched off"
            return
        device = wp.get_device(getattr(solver, "device", None))
        if not capture_supported(device):
            self.reason = f"Warp {wp.config.version} cannot record on {device}"
        elif device.is_capturing:
            self.reason = f"a capture is already running on {device}"
        elif not kernel_dots(solver):
            self.reason = "the solver has no Style3D PCG solve to put the dot products on"
        else:
            self.device = device

    @property
    def active(self) -> bool:
        return self.device is not None

    def run(self, work, s0, s1, *variant):
        """``work(s0, s1, *variant)``, recorded or replayed; returns the (current, spare) states after it."""
        if self.device is None:
            return work(s0, s1, *variant)
        key = (variant, id(s0), id(s1))
        hit = self._graphs.get(key)
        if hit is not None:
            wp.capture_launch(hit[0])
            self.replayed += 1
            return hit[1], hit[2]
        wp.capture_begin(self.device)
        try:
            out = work(s0, s1, *variant)
        finally:
            graph = wp.capture_end(self.device)
        wp.capture_launch(graph)  # a capture records without running (CPU and CUDA alike)
        # the states are kept with the graph: their ids stay theirs while it lives
        self._graphs[key] = (graph, out[0], out[1], s0, s1)
        self.recorded += 1
        return out

    def close(self) -> None:
        """Release the recordings (and the arrays they hold)."""
        self._graphs.clear()

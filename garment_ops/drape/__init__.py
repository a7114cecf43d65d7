"""Draping sewing patterns on bodies with Newton's Style3D cloth solver (on the CPU, or CUDA: ``DrapeSettings.device``).

    from garment_ops.drape import Draper
    draper = Draper()                      # one per process/core: kernels load once
    result = draper.drape(sample, body)    # a DrapeResult: status, reason, verts, quality
    result.verts                           # (n, 3) float32 metres, template topology, seams welded
    result.report()                        # JSON-ready: status, reason, every quality figure

The method (builder -> model -> states -> solver):

1. **Sew** (:func:`sewing.sew`): the stitched vertex pairs of the pattern are
   welded by union-find, so the simulation mesh is one closed-up garment; every
   triangle keeps its own panel-space rest shape (Style3D's ``panel_indices``).
   Gathered edges get a pre-gathered rest shape (:func:`sewing.pregather`).
   Seams whose copies lie more than 60 cm apart in the layout would be sewn by
   shrinking springs and welded after (not used by our patterns; see
   :data:`sewing.SPRING_SEAM_GAP_M`).
2. **Place** (:func:`placement.place`): the frontal layout of the patterns
   (front panels at x = u, back panels at x = -u, z = v) gives x and z; a depth
   map of the body gives y, with front-to-back seams on the body's mid-plane and
   the panels on a shell 1.5 cm outside it. Sleeves become tubes round the arm
   bone (shoulder -> elbow -> wrist joints), slid along the arm to meet the
   armhole; bodice parts lying over the A-pose arm are pushed off it; a skirt
   becomes a cone of horizontal rows round the hips and legs; a small ripple
   seeds folds; anything still inside the collision body is pushed 6 mm out.
3. **Build** (:func:`builder.build_model`): ``style3d.add_cloth_mesh`` with the
   material's stiffness (:mod:`.stiffness`), the body's collision proxy as a
   static mesh shape, soft contacts. One model per drape (per topology: a
   spring-sewn garment gets a second after welding); the phases below change
   its material in place (:mod:`.material_switch`).
4. **Fall soft, then settle** (:class:`Draper`): 60 frames/s, 5 solver steps
   per frame (300 Hz), 3 non-linear and 5 PCG iterations; body collision
   detection before every step (one particle-vs-body-mesh kernel,
   :mod:`.contacts`); cloth self-collision (its broad phase once per frame,
   edge-face untangling only while a tangle test finds the cloth passing
   through itself, :mod:`.tangle`). First 60 frames (1 s) with stretch and shear scaled down to
   rho g L / 0.02 (34-57 N/m on default garments, L the farthest a vertex hangs
   from a support, so the cloth hangs about 2 % long) while the vertices the
   garment hangs from (a skirt's waistband, the shoulder seams) are held (put
   back after every step): Style3D's fixed system
   matrix resists out-of-plane motion in proportion to the membrane stiffness,
   and with the real 300-3000 N/m a flared hem that has to buckle into folds
   stays a rigid cone (a hanging trapezoid of 950 N/m cloth did not move in
   2 s at 300 Hz, drooped 4 cm at 2400 Hz, and fell 19 cm in 0.3 s at 10 N/m).
   Then the real material, nothing held, until static: mean speed below
   5 mm/s *and* no vertex moved more than 2 mm over the last 6 frames (0.1 s),
   up to 240 frames. The end state is an equilibrium of the real material (an
   equilibrium check continues it at a quarter step: 5 / 15 mm mean / p95 at
   most); the soft phase is the path to it. Budget 90 s per attempt; a failed attempt is retried once with
   half the time step, one more iteration and self-collision on.
5. **Measure** (:mod:`.quality`) against the full-resolution body, and classify
   (reason codes in :data:`REASONS`, thresholds in :class:`Tolerances`).

Material (see :mod:`.stiffness`): ``tri_aniso_ke = (stretch, stretch, shear)``
N/m, ``edge_aniso_ke = bend / 3.2`` per direction, areal density 0.15 kg/m^2.
Bending shows at default resolution: a denim-like 5e-5 N*m skirt stands about
1 cm further out and falls in fewer folds than a chiffon-like 1e-6 N*m one. At
coarse resolution (5 cm edges) both bending lengths are below the mesh spacing
and the folds are the mesh's.

Fit rules learnt from failed drapes (in the patterns): shirt armholes may end
below the chest line, short sleeves taper in proportion to their length, kimono
sleeves run at 0.75 of the arm's angle and end 4 cm before the wrist; tight
rings round the arm root or a sleeve caught on the hand had stretched the cloth
by 20-50 %. Known limits: folds below the mesh spacing of coarse drapes are not
resolved; a drape that fails once costs its retry (30-75 s).
"""

from .draper import Draper
from .result import REASONS, DrapeResult, Quality, Tolerances
from .settings import DrapeSettings
from .stiffness import DENSITY, style3d_stiffness

__all__ = ["Draper", "DrapeSettings", "DrapeResult", "Quality", "Tolerances", "REASONS", "DENSITY", "style3d_stiffness"]

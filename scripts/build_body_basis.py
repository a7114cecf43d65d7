"""Rebuild the shipped 10-d body shape basis from anny.

    ANNY_CACHE_DIR=~/.cache/anny python scripts/build_body_basis.py [--out garment_ops/body/data] [--seed N]

Needs the ``bodybuild`` extra (anny 0.6.2, torch) plus ``fast-simplification``
for the collision proxy; takes a few minutes (the first anny build of this
configuration ~60-90 s and a cache of a few hundred MB under ``ANNY_CACHE_DIR``).
Evaluating the result needs neither anny nor torch: see ``garment_ops.body``.

What it does:

1. Samples ``--samples`` adult female anny bodies: calibrated phenotypes
   (``SimpleShapeDistribution`` conditioned on morphological age 20-60, gender 1)
   plus 18 torso/limb local changes ~ N(0, 0.3^2) clipped to [-1, 1], and turns
   each into anny's blendshape coefficients c (vertices and bone heads are
   linear in c).
2. Poses every body the same way: anny's rest pose (MakeHuman's A-pose) with
   each upper-arm subtree rotated by one fixed angle about its own shoulder
   joint (chosen so the mean body's upper arms are 45 deg below horizontal).
   The root never moves, the rotation is the same for every body and the pivot
   is itself linear in c, so posed vertices and joints stay exactly linear in c.
3. PCA of the posed bodies in coefficient space, with a metric that is the
   squared vertex distance plus weighted squared joint distances; the first 10
   components, scaled by their standard deviation, form B (B ~ N(0, I) over the
   sampled population).
4. Landmark vertices (acromion, side neck point, armpit, crotch) chosen on the
   mean body, a per-vertex arm weight (skinning weight on the upper-arm
   subtrees, used to exclude arms from girths), and a decimated watertight
   collision proxy whose vertices are fixed barycentric combinations of the
   full body's vertices.
5. Writes ``body_basis.npz`` (float32 arrays) and ``body_basis.json``
   (provenance: anny version, seed, sample count, variance kept, timings).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

try:
    from garment_ops.body.geometry import barycentric, closest_points_on_mesh
except ModuleNotFoundError:  # run from a checkout without `pip install -e .`
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from garment_ops.body.geometry import barycentric, closest_points_on_mesh

TOPOLOGY = "anny-noeyes-notongue"
NUM_BETAS = 10
ARM_ANGLE_DEG = 45.0
LOCAL_CHANGES = (
    "measure-bust-circ-incr",
    "measure-underbust-circ-incr",
    "measure-waist-circ-incr",
    "measure-hips-circ-incr",
    "measure-shoulder-dist-incr",
    "measure-napetowaist-dist-incr",
    "measure-waisttohip-dist-incr",
    "measure-frontchest-dist-incr",
    "torso-vshape-incr",
    "buttocks-volume-incr",
    "stomach-pregnant-incr",
    "measure-neck-circ-incr",
    "measure-upperarm-circ-incr",
    "measure-upperarm-length-incr",
    "measure-lowerarm-length-incr",
    "measure-thigh-circ-incr",
    "measure-upperleg-height-incr",
    "measure-lowerleg-height-incr",
)
LOCAL_CHANGE_STD = 0.3
AGE_RANGE_YEARS = (20.0, 60.0)
# Named joints exported by garment_ops.body (name -> anny bone whose head it is).
JOINT_BONES = {
    "pelvis": "root",
    "waist": "spine03",
    "chest": "spine01",
    "neck": "neck01",
    "head": "head",
    "shoulder_l": "upperarm01.L",
    "shoulder_r": "upperarm01.R",
    "elbow_l": "lowerarm01.L",
    "elbow_r": "lowerarm01.R",
    "wrist_l": "wrist.L",
    "wrist_r": "wrist.R",
    "hip_l": "upperleg01.L",
    "hip_r": "upperleg01.R",
    "knee_l": "lowerleg01.L",
    "knee_r": "lowerleg01.R",
    "ankle_l": "foot.L",
    "ankle_r": "foot.R",
}
# Weight of one joint coordinate in the PCA metric, relative to one vertex coordinate.
JOINT_METRIC_WEIGHT = 100.0
PROXY_TARGET_FACES = 8000
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "garment_ops" / "body" / "data"


def _subtree(parents: list[int], root: int) -> list[int]:
    out = [root]
    for i, p in enumerate(parents):
        if p in out and i not in out:
            out.append(i)
    return out


def _rot_y(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def sample_coefficients(model, n: int, seed: int):
    """Blendshape coefficients (n, K) float64 of n sampled adult female bodies."""
    import torch
    from anny.shape_distribution import SimpleShapeDistribution

    torch.manual_seed(seed)
    dt = model.dtype
    dist = SimpleShapeDistribution(
        model,
        morphological_age_distribution=torch.distributions.Uniform(
            torch.tensor(AGE_RANGE_YEARS[0], dtype=dt), torch.tensor(AGE_RANGE_YEARS[1], dtype=dt)
        ),
        gender_distribution=torch.distributions.Uniform(
            torch.tensor(0.999, dtype=dt), torch.tensor(1.0, dtype=dt)
        ),
    )
    _, phen = dist.sample(n)
    phen["gender"] = torch.ones(n, dtype=dt)
    phen_t = torch.stack([phen[k] for k in model.phenotype_labels], dim=1)
    lc = torch.clamp(torch.randn(n, len(model.local_change_labels), dtype=dt) * LOCAL_CHANGE_STD, -1, 1)
    fa = torch.zeros(n, len(model.facial_action_labels), dtype=dt)
    with torch.no_grad():
        c = model._get_phenotype_blendshape_coefficients(phen_t, lc, fa)
    stats = {k: [float(v.min()), float(v.mean()), float(v.max())] for k, v in phen.items()}
    return c.numpy(), stats


def posed_linear_model(model):
    """Posed template and blendshapes, exactly linear in the coefficients.

    Returns (T (V,3), S (K,V,3), J0 (nb,3), SJ (K,nb,3), arm_weight (V,), phi):
    posed vertices = T + c @ S, posed bone heads = J0 + c @ SJ.
    """
    T = model.template_vertices.numpy().astype(np.float64)
    S = model.blendshapes.numpy().astype(np.float64)
    H = model.template_bone_heads.numpy().astype(np.float64)
    SH = model.bone_heads_blendshapes.numpy().astype(np.float64)
    labels = list(model.bone_labels)
    parents = list(model.bone_parents)
    w = model.vertex_bone_weights.numpy()
    wi = model.vertex_bone_indices.numpy()

    sides = {}
    for side, sign in (("L", 1.0), ("R", -1.0)):
        root = labels.index(f"upperarm01.{side}")
        sub = _subtree(parents, root)
        a = np.zeros(T.shape[0])
        for b in sub:
            a += (w * (wi == b)).sum(axis=1)
        sides[side] = (root, sub, a, sign)
    return T, S, H, SH, labels, sides


def apply_arm_rotation(T, S, H, SH, sides, phi):
    """Rotate each upper-arm subtree by the fixed angle phi about its shoulder joint."""
    Tp, Sp, Hp, SHp = T.copy(), S.copy(), H.copy(), SH.copy()
    for side, (root, sub, a, sign) in sides.items():
        R = _rot_y(sign * phi)
        RmI = R - np.eye(3)
        p0 = H[root]
        pk = SH[:, root]  # (K, 3)
        Tp += a[:, None] * ((T - p0) @ RmI.T)
        Sp += a[None, :, None] * np.einsum("kvj,ij->kvi", S - pk[:, None, :], RmI)
        for b in sub[1:]:
            Hp[b] = H[b] + (H[b] - p0) @ RmI.T
            SHp[:, b] = SH[:, b] + (SH[:, b] - pk) @ RmI.T
    arm_weight = np.maximum(sides["L"][2], sides["R"][2])
    return Tp, Sp, Hp, SHp, arm_weight


def upper_arm_angle_deg(H, labels) -> float:
    s = H[labels.index("upperarm01.L")]
    e = H[labels.index("lowerarm01.L")]
    d = e - s
    return math.degrees(math.atan2(-d[2], d[0]))


def pca(C, T, S, H, SH, joint_idx):
    """PCA in coefficient space under the vertex + joint metric.

    Returns mean verts (V,3), dirs (10,V,3), mean bone heads, dirs, variance kept, sigma.
    """
    n, K = C.shape
    cm = C.mean(axis=0)
    Cc = C - cm
    wj = math.sqrt(JOINT_METRIC_WEIGHT)
    D = np.concatenate([S.reshape(K, -1), wj * SH[:, joint_idx].reshape(K, -1)], axis=1)  # (K, d)
    Q, R = np.linalg.qr(D.T)  # D.T = Q R, Q (d, K)
    Z = Cc @ R.T  # (n, K): coordinates of the bodies in the orthonormal basis Q
    _, sv, Vt = np.linalg.svd(Z, full_matrices=False)
    var = sv**2 / (n - 1)
    kept = float(var[:NUM_BETAS].sum() / var.sum())
    # Coefficient-space directions a_j with D.T a_j = Q Vt_j * sigma_j.
    A = np.linalg.lstsq(R, (Vt[:NUM_BETAS] * np.sqrt(var[:NUM_BETAS])[:, None]).T, rcond=None)[0].T  # (10, K)
    mean_v = T + np.tensordot(cm, S, 1)
    dirs_v = np.tensordot(A, S, 1)
    # Deterministic signs (SVD signs are arbitrary): positive B_i grows the body,
    # i.e. moves vertices away from the centroid on average.
    grow = np.einsum("kvj,vj->k", dirs_v, mean_v - mean_v.mean(axis=0))
    flip = np.where(grow < 0, -1.0, 1.0)
    A = A * flip[:, None]
    dirs_v = dirs_v * flip[:, None, None]
    mean_h = H + np.tensordot(cm, SH, 1)
    dirs_h = np.tensordot(A, SH, 1)
    # Scores of the samples, for checking: Cc @ pinv(A) ~ N(0, I).
    return mean_v, dirs_v, mean_h, dirs_h, kept, var, cm, A


def choose_landmarks(V, faces, arm_weight, H, labels):
    """Vertex indices of landmarks on the mean body (V (n,3) metres, floor at z = 0)."""
    sh = H[labels.index("upperarm01.L")]
    neck2 = H[labels.index("neck02")]
    torso = arm_weight < 0.5
    # Acromion: the highest vertex above the left shoulder joint (within 1.5 cm in x and 3 cm in y).
    band = (np.abs(V[:, 0] - sh[0]) < 0.015) & (np.abs(V[:, 1] - sh[1]) < 0.03) & (V[:, 2] > sh[2])
    acr_l = int(np.flatnonzero(band)[np.argmax(V[band, 2])])
    # Side neck point: on the upper profile of the shoulder line (a 2 cm coronal band through the
    # neck), the point farthest below the chord from the neck side (at neck02 height) to the acromion.
    cb = torso & (np.abs(V[:, 1] - neck2[1]) < 0.01) & (V[:, 0] > 0.0) & (V[:, 0] < V[acr_l, 0]) & (V[:, 2] > sh[2] - 0.02) & (V[:, 2] < neck2[2])
    idx = np.flatnonzero(cb)
    # Upper profile: per 3 mm x-bin keep the highest vertex.
    bins = np.floor(V[idx, 0] / 0.003).astype(int)
    prof = {}
    for i, b in zip(idx, bins):
        if b not in prof or V[i, 2] > V[prof[b], 2]:
            prof[b] = i
    pidx = np.array([prof[b] for b in sorted(prof)])
    p0 = V[pidx[0], [0, 2]]
    p1 = V[acr_l, [0, 2]]
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = V[pidx][:, [0, 2]] - p0
    below = rel[:, 0] * d[1] - rel[:, 1] * d[0]  # >0 below the chord
    snp_l = int(pidx[np.argmax(below)])
    # Crotch: the lowest vertex within 5 mm of the midplane x = 0 between knees and hips.
    hip = H[labels.index("upperleg01.L")]
    knee = H[labels.index("lowerleg01.L")]
    mid = (np.abs(V[:, 0]) < 0.005) & (V[:, 2] > knee[2]) & (V[:, 2] < hip[2]) & (np.abs(V[:, 1] - hip[1]) < 0.06)
    crotch = int(np.flatnonzero(mid)[np.argmin(V[mid, 2])])
    # Armpit: the lowest vertex of the left torso/arm seam region: among vertices with an arm
    # weight between 0.2 and 0.8, near the shoulder in y, below the shoulder joint, the lowest
    # one with x inside the shoulder joint.
    seam = (arm_weight > 0.2) & (arm_weight < 0.8) & (V[:, 0] > 0) & (V[:, 0] < sh[0]) & (V[:, 2] < sh[2]) & (np.abs(V[:, 1] - sh[1]) < 0.03)
    armpit_l = int(np.flatnonzero(seam)[np.argmin(V[seam, 2])])
    return {"acromion_l": acr_l, "side_neck_l": snp_l, "crotch": crotch, "armpit_l": armpit_l}


def mirror_index(V, i):
    """Index of the vertex nearest to the mirror image (in x) of vertex i."""
    p = V[i] * np.array([-1.0, 1.0, 1.0])
    return int(np.argmin(((V - p) ** 2).sum(axis=1)))


def build_proxy(V, faces, target_faces, log):
    """Decimate the mean body to a watertight proxy; bind its vertices to the full body.

    Returns proxy faces (m,3) int32, bound face ids (p,) int32, barycentrics (p,3) float32.
    """
    import fast_simplification
    import trimesh

    for attempt, (red, agg) in enumerate([(None, 7), (None, 5), (None, 3), (0.02, 7), (-0.02, 7)]):
        reduction = 1.0 - target_faces / len(faces) + (red or 0.0)
        pv, pf = fast_simplification.simplify(V.astype(np.float32), faces.astype(np.int32), target_reduction=reduction, agg=agg)
        pm = trimesh.Trimesh(pv, pf, process=True)
        ok = pm.is_watertight and pm.is_winding_consistent and pm.euler_number == 2 and pm.volume > 0
        ok = ok and (pm.area_faces > 1e-10).all()
        log(f"proxy attempt {attempt}: {len(pm.faces)} faces, watertight={pm.is_watertight}, euler={pm.euler_number}, ok={ok}")
        if ok:
            break
    else:
        raise RuntimeError("no watertight proxy found")
    closest, tri, dist = closest_points_on_mesh(pm.vertices, V, faces)
    log(f"proxy vertices to full surface: max {1000 * dist.max():.2f} mm")
    bary = barycentric(closest, V[faces[tri]])
    bary = np.clip(bary, 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    return pm.faces.astype(np.int32), tri.astype(np.int32), bary.astype(np.float32), pm


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default: the shipped data)")
    parser.add_argument("--no-check", action="store_true", help="skip the corner and population checks")
    parser.add_argument("--samples", type=int, default=4000, help="bodies sampled for the PCA")
    parser.add_argument("--seed", type=int, default=20260101, help="torch seed of the body sampler")
    args = parser.parse_args(argv)
    t0 = time.time()

    def log(msg):
        print(f"[{time.time() - t0:6.1f}s] {msg}", flush=True)

    import anny
    import torch

    torch.set_num_threads(2)
    model = anny.Anny(topology=TOPOLOGY, local_changes=list(LOCAL_CHANGES), skinning_method="lbs")
    log(f"anny {anny.__version__} model: {model.template_vertices.shape[0]} verts, {model.blendshapes.shape[0]} blendshapes")
    faces = model.faces.numpy().astype(np.int64)
    C, phen_stats = sample_coefficients(model, args.samples, args.seed)
    log(f"sampled {len(C)} bodies")

    T, S, H, SH, labels, sides = posed_linear_model(model)
    cm = C.mean(axis=0)
    angle0 = upper_arm_angle_deg(H + np.tensordot(cm, SH, 1), labels)
    phi = math.radians(ARM_ANGLE_DEG - angle0)
    Tp, Sp, Hp, SHp, arm_weight = apply_arm_rotation(T, S, H, SH, sides, phi)
    angle1 = upper_arm_angle_deg(Hp + np.tensordot(cm, SHp, 1), labels)
    log(f"rest upper-arm angle {angle0:.2f} deg -> rotated by {math.degrees(phi):.2f} -> {angle1:.2f} deg")

    joint_names = list(JOINT_BONES)
    joint_idx = [labels.index(JOINT_BONES[k]) for k in joint_names]
    mean_v, dirs_v, mean_h, dirs_h, kept, var, cm, A = pca(C, Tp, Sp, Hp, SHp, joint_idx)
    log(f"PCA: 10 components keep {100 * kept:.3f} % of the variance; sd {np.sqrt(var[:12]).round(4).tolist()}")

    # Floor at z = 0 for the mean (make_body shifts every body to its own floor).
    zmin = mean_v[:, 2].min()
    mean_v[:, 2] -= zmin
    mean_h[:, 2] -= zmin

    # Orientation check: outward normals.
    tri = mean_v[faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    log(f"mean body: height {100 * mean_v[:, 2].max():.1f} cm, volume {vol * 1000:.1f} L")
    if vol < 0:
        faces = faces[:, ::-1].copy()

    lm = choose_landmarks(mean_v, faces, arm_weight, mean_h, labels)
    lm["acromion_r"] = mirror_index(mean_v, lm["acromion_l"])
    lm["side_neck_r"] = mirror_index(mean_v, lm["side_neck_l"])
    lm["armpit_r"] = mirror_index(mean_v, lm["armpit_l"])
    log(f"landmarks {lm}: z(cm) {[round(100 * mean_v[i, 2], 1) for i in lm.values()]}")

    pfaces, pface_ids, pbary, pm = build_proxy(mean_v, faces, PROXY_TARGET_FACES, log)
    log(f"proxy: {len(pm.vertices)} verts, {len(pfaces)} faces")

    args.out.mkdir(parents=True, exist_ok=True)
    lm_names = sorted(lm)
    npz_path = args.out / "body_basis.npz"
    np.savez_compressed(
        npz_path,
        mean_verts=mean_v.astype(np.float32),
        dir_verts=dirs_v.astype(np.float32),
        faces=faces.astype(np.int32),
        joint_names=np.array(joint_names),
        mean_joints=mean_h[joint_idx].astype(np.float32),
        dir_joints=dirs_h[:, joint_idx].astype(np.float32),
        arm_weight=arm_weight.astype(np.float16),
        landmark_names=np.array(lm_names),
        landmark_verts=np.array([lm[k] for k in lm_names], dtype=np.int32),
        proxy_faces=pfaces,
        proxy_face_ids=pface_ids,
        proxy_bary=pbary,
        component_sd=np.sqrt(var[:NUM_BETAS]).astype(np.float32),
        provenance=np.array(json.dumps({"anny_version": anny.__version__, "seed": args.seed, "samples": args.samples, "variance_kept": kept, "topology": TOPOLOGY})),
    )
    meta = {
        "source": "anny",
        "anny_version": anny.__version__,
        "torch_version": torch.__version__,
        "topology": TOPOLOGY,
        "seed": args.seed,
        "samples": args.samples,
        "num_betas": NUM_BETAS,
        "variance_kept": kept,
        "explained_variance_ratio": (var[:20] / var.sum()).tolist(),
        "population": {
            "gender": 1.0,
            "morphological_age_years": list(AGE_RANGE_YEARS),
            "phenotype_stats_min_mean_max": phen_stats,
            "local_changes": list(LOCAL_CHANGES),
            "local_change_distribution": f"N(0, {LOCAL_CHANGE_STD}^2) clipped to [-1, 1]",
        },
        "pose": {
            "description": "anny rest A-pose, upper-arm subtrees rotated about their shoulder joints by a fixed angle; root fixed",
            "rest_upper_arm_angle_deg": angle0,
            "rotation_deg": math.degrees(phi),
            "mean_upper_arm_angle_deg": angle1,
        },
        "metric": f"squared vertex distance + {JOINT_METRIC_WEIGHT} x squared distance of the named joints",
        "joint_bones": JOINT_BONES,
        "landmarks": lm,
        "proxy": {"verts": int(len(pm.vertices)), "faces": int(len(pfaces))},
        "units": "metres, z up, front is -y, +x is the model's left; mean floor at z = 0",
        "build_seconds": round(time.time() - t0, 1),
    }
    (args.out / "body_basis.json").write_text(json.dumps(meta, indent=2) + "\n")
    log(f"wrote {npz_path} ({npz_path.stat().st_size / 1e6:.2f} MB)")
    if args.out.resolve() == DEFAULT_OUT.resolve() and not args.no_check:
        meta["checks"] = check_shipped_basis(log)
        (args.out / "body_basis.json").write_text(json.dumps(meta, indent=2) + "\n")
    else:
        log("not the shipped data folder: skipping the corner / population checks")
    return 0


def check_shipped_basis(log) -> dict:
    """Measure all 2^10 corners of the BETA_BOUND box and 300 sampled bodies of the
    shipped basis; check that no arm enters the torso at the corners that are extreme
    in height or waist. Returns the ranges (cm) for the provenance file."""
    import itertools

    from garment_ops.body import BETA_BOUND, NUM_BETAS, load_basis, make_body, measure, sample_betas
    from garment_ops.body.geometry import vertex_normals, winding_numbers

    load_basis.cache_clear()
    keys = ["height_cm", "chest_cm", "waist_cm", "hip_cm", "arm_length_cm", "shoulder_width_cm", "neck_cm", "upper_arm_cm", "wrist_cm"]

    def ranges(betas_list):
        rows = np.array([[getattr(m, k) for k in keys] for m in (measure(make_body(b)) for b in betas_list)])
        return rows, {k: [float(rows[:, i].min()), float(rows[:, i].mean()), float(rows[:, i].max())] for i, k in enumerate(keys)}

    corners = [BETA_BOUND * np.array(c, dtype=float) for c in itertools.product((-1, 1), repeat=NUM_BETAS)]
    rows, corner_ranges = ranges(corners)
    log(f"corners of |B_i| <= {BETA_BOUND}: " + ", ".join(f"{k} {v[0]:.1f}..{v[2]:.1f}" for k, v in corner_ranges.items()))
    rng = np.random.default_rng(0)
    _, sampled = ranges([sample_betas(rng) for _ in range(300)])
    log("300 sampled bodies (min/mean/max): " + ", ".join(f"{k} {v[0]:.1f}/{v[1]:.1f}/{v[2]:.1f}" for k, v in sampled.items()))
    basis = load_basis()
    arm = np.flatnonzero((basis.arm_weight > 0.95) & (basis.mean_verts[:, 2] < basis.mean_verts[basis.landmarks["armpit_l"], 2]))
    arm = arm[:: max(1, len(arm) // 200)]
    worst = 0.0
    for i in range(len(keys)):
        for idx in (rows[:, i].argmin(), rows[:, i].argmax()):
            body = make_body(corners[idx])
            inner = body.verts[arm] - 2e-3 * vertex_normals(body.verts, body.faces)[arm]
            worst = max(worst, float(winding_numbers(inner, body.verts, body.faces, chunk=8).max()))
    log(f"largest winding number of points inside the arms at the extreme corners: {worst:.3f} (2 = arm inside torso)")
    return {"beta_bound": BETA_BOUND, "corner_ranges_cm_min_mean_max": corner_ranges, "sampled_ranges_cm_min_mean_max": sampled, "arm_max_winding_at_extreme_corners": worst}


if __name__ == "__main__":
    raise SystemExit(main())

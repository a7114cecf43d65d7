"""How ``pbd_skirt.npz`` was made: a flared cloth tube pinned at the waist, draped
over a hip-like solid of revolution by position-based dynamics (distance and
weak bending constraints, Jacobi iterations). Not a cloth simulator: only a
source of realistic, irregular folds for sketch tests until real drapes exist.

    python tests/data/sketch/make_pbd_skirt.py   # about a minute on one core
"""

from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from garment_ops.sketch.shapes import tube  # noqa: E402


def _edges(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _bend_pairs(faces):
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    opp = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    key = np.sort(e, axis=1)
    k = key[:, 0] * 10**7 + key[:, 1]
    order = np.argsort(k)
    same = np.flatnonzero(k[order][1:] == k[order][:-1])
    return np.stack([opp[order[same]], opp[order[same + 1]]], 1)


def simulate(v, f, pinned, collide, steps=250, iters=25, dt=1 / 120, bend_w=0.15):
    x, vel, n = v.copy(), np.zeros_like(v), len(v)
    cons = []
    for pairs, k in ((_edges(f), 1.0), (_bend_pairs(f), bend_w)):
        cons.append((pairs, np.linalg.norm(v[pairs[:, 0]] - v[pairs[:, 1]], axis=1), k))
    w = np.ones(n)
    w[pinned] = 0
    g = np.array([0, 0, -9.81])
    for _ in range(steps):
        p = x + dt * vel + dt * dt * g * (w[:, None] > 0)
        for _ in range(iters):
            for pairs, rest, k in cons:
                d = p[pairs[:, 1]] - p[pairs[:, 0]]
                length = np.linalg.norm(d, axis=1) + 1e-12
                wi, wj = w[pairs[:, 0]], w[pairs[:, 1]]
                corr = (k * (length - rest) / length / (wi + wj + 1e-12))[:, None] * d
                delta, cnt = np.zeros_like(p), np.zeros(n)
                np.add.at(delta, pairs[:, 0], corr * wi[:, None])
                np.add.at(delta, pairs[:, 1], -corr * wj[:, None])
                np.add.at(cnt, pairs[:, 0], 1)
                np.add.at(cnt, pairs[:, 1], 1)
                p += 1.5 * delta / np.maximum(cnt, 1)[:, None]
            p = collide(p)
        vel = (p - x) / dt * 0.985
        x = p
    return x


def hips(p):
    rr = np.hypot(p[:, 0], p[:, 1])
    z = -p[:, 2]
    rad = np.where(z < 0.22, 0.15 + 0.08 * np.clip(z / 0.2, 0, 1), 0.23 - 0.2 * np.clip((z - 0.22) / 0.6, 0, 1))
    m = rr < rad
    p[m, :2] *= (rad[m] / rr[m])[:, None]
    return p


if __name__ == "__main__":
    waist, hem, length = 0.15, 0.36, 0.6
    v, f = tube(lambda th, t: waist + (hem - waist) * t, height=length, n_around=120, n_along=40, top=0.0)
    v += np.random.default_rng(0).normal(0, 1e-4, v.shape)
    x = simulate(v, f, np.flatnonzero(v[:, 2] > -1e-9), hips)
    out = Path(__file__).with_name("pbd_skirt.npz")
    np.savez_compressed(out, verts=x.astype(np.float32), faces=f.astype(np.int32))
    print(f"wrote {out}: {len(x)} vertices, {len(f)} faces")

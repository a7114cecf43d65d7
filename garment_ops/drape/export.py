"""Writing a drape: OBJ with UVs, report JSON."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from garment_ops.errors import MeshError


def write_obj_uv(path: str | os.PathLike, verts: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> Path:
    """Wavefront OBJ with one UV per vertex (``f a/a b/b c/c``), metres.

    verts: (n, 3), faces: (m, 3) 0-based, uv: (n, 2)."""
    v = np.asarray(verts, np.float64)
    f = np.asarray(faces, np.int64)
    t = np.asarray(uv, np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or t.shape != (len(v), 2):
        raise MeshError(f"verts (n, 3) and uv (n, 2) expected, got {v.shape} and {t.shape}")
    if not np.isfinite(v).all():
        raise MeshError("verts contain NaN or infinite values")
    lines = ["# garment_ops drape (template topology, metres)\n"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v.tolist()]
    lines += [f"vt {a:.6f} {b:.6f}\n" for a, b in t.tolist()]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}\n" for a, b, c in f.tolist()]
    path = Path(path)
    with open(path, "w", encoding="ascii") as fh:
        fh.writelines(lines)
    return path


def write_report(path: str | os.PathLike, report: dict) -> Path:
    path = Path(path)
    path.write_text(json.dumps(report, indent=2, sort_keys=False, default=float))
    return path


def to_glb(verts: np.ndarray, faces: np.ndarray, uv: np.ndarray | None = None, *, name: str = "garment",
           extras: dict | None = None) -> bytes:
    """Binary glTF 2.0 (one mesh, one node) of a z-up mesh in metres.

    glTF is y-up: positions are written as (x, z, -y), so the garment stands up in any viewer.
    verts (n, 3), faces (m, 3) 0-based, uv (n, 2) or None (written as TEXCOORD_0, v flipped
    to glTF's top-left origin). ``extras`` (JSON-ready) go into the node, e.g. the design."""
    import struct

    v = np.asarray(verts, np.float64)
    f = np.asarray(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"verts (n, 3) and faces (m, 3) expected, got {v.shape} and {f.shape}")
    if not np.isfinite(v).all():
        raise MeshError("verts contain NaN or infinite values")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise MeshError("faces index vertices that do not exist")
    pos = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1).astype("<f4")
    idx = f.astype("<u4").ravel()
    chunks = [idx.tobytes(), pos.tobytes()]
    accessors = [
        {"bufferView": 0, "componentType": 5125, "count": int(idx.size), "type": "SCALAR"},
        {"bufferView": 1, "componentType": 5126, "count": len(pos), "type": "VEC3",
         "min": pos.min(axis=0).tolist() if len(pos) else [0, 0, 0], "max": pos.max(axis=0).tolist() if len(pos) else [0, 0, 0]},
    ]
    attributes = {"POSITION": 1}
    if uv is not None:
        t = np.asarray(uv, np.float64)
        if t.shape != (len(v), 2):
            raise MeshError(f"uv (n, 2) expected, got {t.shape}")
        tex = np.stack([t[:, 0], 1.0 - t[:, 1]], axis=1).astype("<f4")
        chunks.append(tex.tobytes())
        accessors.append({"bufferView": 2, "componentType": 5126, "count": len(tex), "type": "VEC2"})
        attributes["TEXCOORD_0"] = 2
    views, offset, blob = [], 0, b""
    for i, c in enumerate(chunks):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(c), **({"target": 34963} if i == 0 else {"target": 34962})})
        pad = (-len(c)) % 4
        blob += c + b"\0" * pad
        offset += len(c) + pad
    node = {"mesh": 0, "name": name}
    if extras:
        node["extras"] = extras
    doc = {
        "asset": {"version": "2.0", "generator": "garment_ops"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [node],
        "meshes": [{"name": name, "primitives": [{"attributes": attributes, "indices": 0, "mode": 4, "material": 0}]}],
        "materials": [{"name": "cloth", "doubleSided": True,
                       "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.42, 0.36, 1.0], "metallicFactor": 0.0,
                                                "roughnessFactor": 0.9}}],
        "buffers": [{"byteLength": len(blob)}], "bufferViews": views, "accessors": accessors,
    }
    js = json.dumps(doc, separators=(",", ":"), default=float).encode()
    js += b" " * ((-len(js)) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js
            + struct.pack("<II", len(blob), 0x004E4942) + blob)

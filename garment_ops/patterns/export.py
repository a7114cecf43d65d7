"""Exports of a pattern sample: SVG, DXF (AAMA/ASTM style), JSON spec, OBJ, preview PNG.

All exports lay the panels out flat with the template's fixed layout offsets,
so the same panel sits at the same place for every sample of a type.
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from . import params as P
from .sample import PatternSample, template

_SEAM_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")


def _layout(sample: PatternSample) -> np.ndarray:
    """Flat layout positions of every vertex: (n, 2) cm."""
    tpl = template(sample.garment_type, sample.resolution)
    return sample.mesh.rest_cm + tpl.layout_offsets_cm[sample.mesh.vertex_panel]


def _panel_layout_outline(sample: PatternSample, i: int) -> np.ndarray:
    tpl = template(sample.garment_type, sample.resolution)
    return sample.pattern.panels[i].outline() + tpl.layout_offsets_cm[i]


def _seam_labels(sample: PatternSample) -> dict[tuple[str, str], tuple[str, str]]:
    """(panel, edge) -> (label, colour) for every stitched edge."""
    out = {}
    for k, s in enumerate(sample.pattern.stitches):
        label = chr(ord("A") + k % 26) + (str(k // 26) if k >= 26 else "")
        colour = _SEAM_COLOURS[k % len(_SEAM_COLOURS)]
        out[(s.a.panel, s.a.edge)] = (label, colour)
        out[(s.b.panel, s.b.edge)] = (label, colour)
    return out


def to_svg(sample: PatternSample) -> str:
    """The panels as an SVG drawing in centimetres (y up turned to SVG's y down),
    cut lines in black, seams coloured and labelled with matching letters."""
    tpl = template(sample.garment_type, sample.resolution)
    labels = _seam_labels(sample)
    outlines = [_panel_layout_outline(sample, i) for i in range(len(sample.pattern.panels))]
    allp = np.concatenate(outlines)
    lo, hi = allp.min(axis=0) - 5.0, allp.max(axis=0) + 5.0
    w, h = hi - lo

    def xy(p):
        return f"{p[0] - lo[0]:.2f},{hi[1] - p[1]:.2f}"

    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.1f}cm" height="{h:.1f}cm" viewBox="0 0 {w:.2f} {h:.2f}">',
        f"<title>{escape(sample.garment_type)} pattern</title>",
        '<rect x="0" y="0" width="100%" height="100%" fill="white"/>',
    ]
    for i, panel in enumerate(sample.pattern.panels):
        off = tpl.layout_offsets_cm[i]
        parts.append(f'<g id="{escape(panel.name)}">')
        ring = " ".join(xy(p) for p in outlines[i])
        parts.append(f'<polygon points="{ring}" fill="#f4efe6" stroke="black" stroke-width="0.25"/>')
        for e in panel.edges:
            if (panel.name, e.name) in labels:
                lab, col = labels[(panel.name, e.name)]
                pts = " ".join(xy(p + off) for p in e.points)
                parts.append(f'<polyline points="{pts}" fill="none" stroke="{col}" stroke-width="0.6"/>')
                mid = e.points[len(e.points) // 2] + off
                c = outlines[i].mean(axis=0)
                lp = mid + 2.5 * (c - mid) / (np.linalg.norm(c - mid) + 1e-9)
                parts.append(f'<text x="{lp[0] - lo[0]:.2f}" y="{hi[1] - lp[1]:.2f}" font-size="2.2" fill="{col}" text-anchor="middle">{lab}</text>')
        c = outlines[i].mean(axis=0)
        parts.append(f'<text x="{c[0] - lo[0]:.2f}" y="{hi[1] - c[1]:.2f}" font-size="2.5" text-anchor="middle">{escape(panel.name)}</text>')
        # grain line through the panel centre
        g = np.radians(panel.grain_deg)
        dg = 8.0 * np.array([np.cos(g), np.sin(g)])
        parts.append(f'<line x1="{c[0] - dg[0] - lo[0]:.2f}" y1="{hi[1] - (c[1] - dg[1]) + 3:.2f}" x2="{c[0] + dg[0] - lo[0]:.2f}" y2="{hi[1] - (c[1] + dg[1]) + 3:.2f}" stroke="#555" stroke-width="0.2" stroke-dasharray="1,0.6"/>')
        parts.append("</g>")
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def write_dxf(sample: PatternSample, path: str | Path) -> None:
    """An AAMA/ASTM-style DXF: one block per piece, millimetres.

    Layer 1: the cut line (a closed polyline) and the piece's annotation text
    ("Piece Name:", "Quantity:", "Material:"); layer 7: the grain line; layer 8:
    seam lines (each stitched edge, labelled like the SVG); layer 4: a notch at
    each end of every seam. Each block is inserted at the template layout.
    """
    import ezdxf

    doc = ezdxf.new("R2000")
    doc.header["$INSUNITS"] = 4  # millimetres
    doc.header["$MEASUREMENT"] = 1
    for layer in ("1", "4", "7", "8"):
        doc.layers.add(layer)
    msp = doc.modelspace()
    tpl = template(sample.garment_type, sample.resolution)
    labels = _seam_labels(sample)
    for i, panel in enumerate(sample.pattern.panels):
        blk = doc.blocks.new(name=panel.name.upper())
        outline = panel.outline() * 10.0
        blk.add_lwpolyline([tuple(p) for p in outline], close=True, dxfattribs={"layer": "1"})
        c = outline.mean(axis=0)
        for k, text in enumerate((f"Piece Name: {panel.name}", "Quantity: 1", f"Material: {sample.garment_type}", "Size: sample")):
            blk.add_text(text, dxfattribs={"layer": "1", "height": 12.0, "insert": (c[0] - 60.0, c[1] - 20.0 * k)})
        g = np.radians(panel.grain_deg)
        dg = 80.0 * np.array([np.cos(g), np.sin(g)])
        blk.add_line(tuple(c - dg + (0, 60)), tuple(c + dg + (0, 60)), dxfattribs={"layer": "7"})
        for e in panel.edges:
            if (panel.name, e.name) in labels:
                lab, _ = labels[(panel.name, e.name)]
                pts = e.points * 10.0
                blk.add_lwpolyline([tuple(p) for p in pts], dxfattribs={"layer": "8"})
                mid = pts[len(pts) // 2]
                blk.add_text(lab, dxfattribs={"layer": "8", "height": 15.0, "insert": tuple(mid)})
                for end in (pts[0], pts[-1]):
                    blk.add_point(tuple(end), dxfattribs={"layer": "4"})
        msp.add_blockref(panel.name.upper(), tuple(tpl.layout_offsets_cm[i] * 10.0))
    doc.saveas(str(path))


def spec(sample: PatternSample) -> dict:
    """The JSON spec of a sample (see ``garment pattern`` in the README)."""
    g_specs = P.specs(type(sample.params))
    m_specs = P.specs(type(sample.material))
    return {
        "garment_type": sample.garment_type,
        "resolution": sample.resolution,
        "seed": sample.seed,
        "parameters": {
            s.name: {"value": getattr(sample.params, s.name), "unit": s.unit, "low": s.low, "high": s.high, "doc": s.doc}
            for s in g_specs
        },
        "parameter_names": [s.name for s in g_specs],
        "parameter_values": P.to_vector(sample.params).tolist(),
        "material": {s.name: {"value": getattr(sample.material, s.name), "unit": s.unit, "low": s.low, "high": s.high} for s in m_specs},
        "body_betas": None if sample.betas is None else list(sample.betas),
        "body_measurements_cm": sample.measurements.to_dict(),
        "vertex_count": int(sample.mesh.rest_cm.shape[0]),
        "face_count": int(sample.mesh.faces.shape[0]),
        "panels": [
            {
                "name": p.name,
                "side": p.side,
                "role": p.role,
                "grain_deg": p.grain_deg,
                "area_cm2": sample.pattern.panel(p.name).area,
                "outline": p.outline.tolist(),
            }
            for p in sample.panels
        ],
        "stitches": [
            {
                "name": s.name,
                "a": s.a.tolist(),
                "b": s.b.tolist(),
                "gather": s.gather,
                "a_edge": f"{ps.a.panel}.{ps.a.edge}",
                "b_edge": f"{ps.b.panel}.{ps.b.edge}",
                "a_length_cm": sample.pattern.stitch_length(ps.a),
                "b_length_cm": sample.pattern.stitch_length(ps.b),
            }
            for s, ps in zip(sample.stitches, sample.pattern.stitches)
        ],
    }


def write_json(sample: PatternSample, path: str | Path) -> None:
    Path(path).write_text(json.dumps(spec(sample), indent=1) + "\n")


def write_panels_obj(sample: PatternSample, path: str | Path) -> None:
    """The template mesh flat in pattern space: x, y in centimetres (each panel
    in its own frame, shifted by the fixed layout), z = 0, with UVs; one
    ``g`` group per panel."""
    xy = _layout(sample)
    uv = sample.mesh.uv
    lines = [f"# {sample.garment_type} template mesh, flat, centimetres", f"# vertices {len(xy)} faces {len(sample.mesh.faces)}"]
    lines += [f"v {p[0]:.5f} {p[1]:.5f} 0" for p in xy]
    lines += [f"vt {t[0]:.6f} {t[1]:.6f}" for t in uv]
    vp = sample.mesh.vertex_panel
    for i, panel in enumerate(sample.panels):
        lines.append(f"g {panel.name}")
        for f in sample.mesh.faces[vp[sample.mesh.faces[:, 0]] == i] + 1:
            lines.append(f"f {f[0]}/{f[0]} {f[1]}/{f[1]} {f[2]}/{f[2]}")
    Path(path).write_text("\n".join(lines) + "\n")


def write_preview(sample: PatternSample, path: str | Path, title: str | None = None) -> None:
    """A PNG of the flat panels with their template mesh and coloured seams."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    xy = _layout(sample)
    labels = _seam_labels(sample)
    tpl = template(sample.garment_type, sample.resolution)
    fig, ax = plt.subplots(figsize=(12, 6), dpi=110)
    f = sample.mesh.faces
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    ax.add_collection(LineCollection(xy[edges], colors="#c8c0b0", linewidths=0.3))
    for i, panel in enumerate(sample.pattern.panels):
        off = tpl.layout_offsets_cm[i]
        o = panel.outline() + off
        ax.fill(o[:, 0], o[:, 1], color="#f4efe6", alpha=0.6, zorder=0)
        for e in panel.edges:
            pts = e.points + off
            lab = labels.get((panel.name, e.name))
            ax.plot(pts[:, 0], pts[:, 1], color=lab[1] if lab else "black", lw=1.8 if lab else 1.0)
            if lab:
                mid = pts[len(pts) // 2]
                ax.text(mid[0], mid[1], lab[0], color=lab[1], fontsize=8, ha="center", va="center",
                        bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
        c = o.mean(axis=0)
        ax.text(c[0], c[1], panel.name, fontsize=7, ha="center")
    ax.set_aspect("equal")
    ax.set_xlabel("cm")
    ax.set_title(title or f"{sample.garment_type}: {len(xy)} vertices, {len(f)} faces (seams share letters)")
    fig.tight_layout()
    fig.savefig(str(path))
    plt.close(fig)

// Downloads: OBJ written here from the shown garment mesh (v, vt, f v/vt), the rest
// from the service (glTF binary, SVG, DXF) or from the state (JSON).

/** Wavefront OBJ of a typed mesh; faces 1-based, with vt where the mesh has UVs. */
export function objText(mesh, header = "") {
  const { vertices: v, faces: f, uv } = mesh;
  const out = [];
  if (header) header.split("\n").forEach((l) => out.push(`# ${l}`));
  out.push(`# ${v.length / 3} vertices, ${f.length / 3} faces; metres, z up; vt = pattern layout in metres`);
  for (let i = 0; i < v.length; i += 3) out.push(`v ${v[i].toFixed(6)} ${v[i + 1].toFixed(6)} ${v[i + 2].toFixed(6)}`);
  if (uv) for (let i = 0; i < uv.length; i += 2) out.push(`vt ${uv[i].toFixed(6)} ${uv[i + 1].toFixed(6)}`);
  for (let i = 0; i < f.length; i += 3) {
    const a = f[i] + 1;
    const b = f[i + 1] + 1;
    const c = f[i + 2] + 1;
    out.push(uv ? `f ${a}/${a} ${b}/${b} ${c}/${c}` : `f ${a} ${b} ${c}`);
  }
  return out.join("\n") + "\n";
}

/** Offer `data` (Blob or string) as a download named `filename` through an <a download>. */
export function download(data, filename, mime = "application/octet-stream") {
  const blob = data instanceof Blob ? data : new Blob([data], { type: mime });
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  a.style.display = "none";
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 30000);
}

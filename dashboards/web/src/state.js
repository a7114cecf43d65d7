// The page's state, in one object. Panels read it and call the functions in main.js
// to change it; nothing else holds design values.

export const state = {
  /** GET /v1/types answer: {types: {name: {params, loaded, model_version}}, material, body}. */
  schema: null,
  type: null,
  /** {name: value} in the units of /v1/types. */
  params: {},
  material: {},
  betas: new Array(10).fill(0),
  modelVersion: null,
  /** Bumped on every design change; answers for an older generation are dropped. */
  generation: 0,
  /** Predicted garment: {vertices: Float32Array(3n), faces: Uint32Array(3m), uv: Float32Array(2n)|null, generation}. */
  predicted: null,
  /** Simulated garment: {mesh, quality, generation, id} once a simulation finished. */
  simulated: null,
  /** "predicted" | "simulated": which garment the 3D view shows. */
  view: "predicted",
  /** Body mesh {vertices, faces} for state.betas. */
  body: null,
  /** GET /v1/body/silhouette answer for state.betas: the canvas's mannequin {size, px_per_m, polygons}. */
  mannequin: null,
  /** POST /v1/pattern answer {svg, dxf, generation}. */
  pattern: null,
  /** Last /v1/sketch answer's normalised sketch (data: URL) and inferred values. */
  inferred: null,
  /** Texture name and tile size (cm) of the garment. */
  texture: { name: "stripes", tileCm: 4, color: "#3b6fb6" },
  /** Retarget answers [{betas, params, mesh, style_distance, naive_style_distance}]. */
  retarget: null,
};

/** The design as the API takes it. */
export function design() {
  return {
    type: state.type,
    params: { ...state.params },
    material: { ...state.material },
    betas: [...state.betas],
  };
}

/** Mesh JSON {vertices: [[x,y,z]], faces: [[i,j,k]], uv?: [[u,v]]} -> typed arrays. */
export function toTypedMesh(mesh) {
  if (!mesh || !Array.isArray(mesh.vertices) || !Array.isArray(mesh.faces)) {
    throw new Error("The service sent a mesh without vertices or faces.");
  }
  const vertices = new Float32Array(mesh.vertices.length * 3);
  mesh.vertices.forEach((v, i) => {
    vertices[3 * i] = v[0];
    vertices[3 * i + 1] = v[1];
    vertices[3 * i + 2] = v[2];
  });
  const faces = new Uint32Array(mesh.faces.length * 3);
  mesh.faces.forEach((f, i) => {
    faces[3 * i] = f[0];
    faces[3 * i + 1] = f[1];
    faces[3 * i + 2] = f[2];
  });
  let uv = null;
  if (Array.isArray(mesh.uv) && mesh.uv.length === mesh.vertices.length) {
    uv = new Float32Array(mesh.uv.length * 2);
    mesh.uv.forEach((t, i) => {
      uv[2 * i] = t[0];
      uv[2 * i + 1] = t[1];
    });
  }
  return { vertices, faces, uv };
}

/** A checksum of vertex positions, so tests can tell a mesh changed without pixels. */
export function checksum(vertices) {
  if (!vertices) return 0;
  let s = 0;
  for (let i = 0; i < vertices.length; i++) s += vertices[i] * ((i % 7) + 1);
  return Math.round(s * 1e6) / 1e6;
}

// The designers' page: wires the panels (sketch, 3D view, sliders, pattern, retarget, simulate,
// export, open a design, between two designs) to the state in state.js and the service through api.js.

import "./style.css";
import { activity, api, latestOnly } from "./api.js";
import { readDesignFile } from "./designfile.js";
import { download, objText } from "./export.js";
import { Interpolation } from "./interpolate.js";
import { renderQuality } from "./quality.js";
import { wireRetarget } from "./retarget.js";
import { Sliders } from "./sliders.js";
import { SketchPad } from "./sketch.js";
import { checksum, design, state, toTypedMesh } from "./state.js";
import { TEXTURES, fabricTexture, swatch } from "./textures.js";
import { Stage } from "./viewer.js";

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------- status bar

const errors = [];

function setStatus(message, kind = "info") {
  const el = $("status");
  el.textContent = message;
  el.dataset.kind = kind;
  if (kind === "error") errors.push(message);
}

function reportError(err, what) {
  const msg = err && err.message ? err.message : String(err);
  setStatus(what ? `${what}: ${msg}` : msg, "error");
  console.warn(what, err);
}

window.addEventListener("error", (e) => {
  if (/ResizeObserver loop/.test(String(e.message))) return; // benign: a resize settled on the next frame
  reportError(e.error || e.message, "Page error");
});
window.addEventListener("unhandledrejection", (e) => reportError(e.reason, "Page error"));

// ---------------------------------------------------------------- test hook

let meshVersion = 0;
let bodyVersion = 0;
let mannequinVersion = 0;
window.__garment = {
  state,
  errors,
  get meshVersion() {
    return meshVersion;
  },
  get bodyVersion() {
    return bodyVersion;
  },
  /** Bumped whenever the canvas shows a new mannequin (body silhouette). */
  get mannequinVersion() {
    return mannequinVersion;
  },
  /** Requests in flight or queued; 0 when the page is settled. */
  get inflight() {
    return activity.inflight;
  },
  /** Checksum of the shown garment's vertices. */
  checksum() {
    return checksum(shownGarment()?.vertices);
  },
  vertexCount() {
    const m = shownGarment();
    return m ? m.vertices.length / 3 : 0;
  },
  /** The interpolation view: shown step index, step count, version, vertices(), checksum(). */
  get interp() {
    return interp.hook();
  },
  ready: false,
};

// ---------------------------------------------------------------- panels

const stage = new Stage($("viewer"));
const retargetStage = new Stage($("retarget-view"), { spacing: 1.15 });
const interpStage = new Stage($("interp-view"));
const interp = new Interpolation(interpStage, {
  current: () => designJson(),
  schema: () => state.schema,
  setStatus,
  reportError,
  onUse: (d, what) => applyDesign(d, what),
});
const sliders = new Sliders($("sliders"), onSlider);
const pad = new SketchPad($("sketch-canvas"), () => {
  $("infer").disabled = false;
});

function shownGarment() {
  if (state.view === "simulated" && state.simulated) return state.simulated.mesh;
  return state.predicted;
}

/** "simulated" or "predicted": which drape the 3D view (and so every mesh export) shows. */
function shownKind() {
  return state.view === "simulated" && state.simulated ? "simulated" : "predicted";
}

function showGarment() {
  const m = shownGarment();
  stage.setGarment(0, m);
  meshVersion++;
  const info = m ? `${m.vertices.length / 3} vertices · ${m.faces.length / 3} triangles` : "";
  const which = shownKind();
  const stale = which === "simulated" && state.simulated.generation !== state.generation ? " (for an earlier design)" : "";
  $("mesh-info").textContent = m ? `${which} drape${stale} · ${info}` : "";
  $("export-which").textContent = `OBJ and glTF export the ${which} drape${stale}, as shown.`;
}

function setView(view) {
  state.view = view === "simulated" && state.simulated ? "simulated" : "predicted";
  for (const v of ["predicted", "simulated"]) {
    const b = $(`view-${v}`);
    b.classList.toggle("active", state.view === v);
    b.setAttribute("aria-pressed", String(state.view === v));
  }
  showGarment();
}

// ---------------------------------------------------------------- requests

let bodyRequest = 0;
let bodyApplied = 0;

const drapeChannel = latestOnly(
  async (gen) => {
    const r = await api.drape(design());
    if (gen < (state.predicted?.generation ?? -1)) return; // an answer for an older design
    state.predicted = { ...toTypedMesh(r.mesh), generation: gen };
    if (r.model_version != null) setModelVersion(r.model_version);
    if (state.view === "simulated") state.view = "predicted";
    setView(state.view);
    setStatus(`Draped the ${state.type} (${state.predicted.vertices.length / 3} vertices).`, "ok");
    patternChannel(gen);
  },
  (err) => reportError(err, "Drape"),
  { delayMs: 15 },
);

const bodyChannel = latestOnly(
  async ({ betas, n }) => {
    const r = await api.body(betas);
    if (n < bodyApplied) return;
    bodyApplied = n;
    state.body = toTypedMesh(r.mesh);
    stage.setBody(0, state.body);
    bodyVersion++;
  },
  (err) => reportError(err, "Body"),
  { delayMs: 15 },
);

let mannequinApplied = 0;

const mannequinChannel = latestOnly(
  async ({ betas, type, n }) => {
    const r = await api.silhouette(betas, type);
    if (n < mannequinApplied) return;
    mannequinApplied = n;
    state.mannequin = r;
    pad.setMannequin(r);
    mannequinVersion++;
  },
  (err) => reportError(err, "Mannequin"),
  { delayMs: 15 },
);

const patternChannel = latestOnly(
  async (gen) => {
    if (gen !== state.generation) return; // the design moved on; a newer request follows
    const r = await api.pattern(design());
    if (gen !== state.generation) return;
    state.pattern = { svg: r.svg, dxf: r.dxf, generation: gen };
    showPattern(r.svg);
  },
  (err) => reportError(err, "Pattern"),
  { delayMs: 250 },
);

function requestBody() {
  bodyRequest++;
  bodyChannel({ betas: [...state.betas], n: bodyRequest });
  requestMannequin();
}

function requestMannequin() {
  bodyRequest++;
  mannequinChannel({ betas: [...state.betas], type: state.type, n: bodyRequest });
}

function changed({ body = false } = {}) {
  state.generation++;
  drapeChannel(state.generation);
  if (body) requestBody();
}

function setModelVersion(v) {
  state.modelVersion = v;
  $("model-version").textContent = v != null ? `model v${v}` : "";
}

// ---------------------------------------------------------------- sliders

function onSlider(group, name, value) {
  if (group === "garment") state.params[name] = value;
  else if (group === "material") state.material[name] = value;
  else if (group === "body") {
    const names = state.schema.body?.names || state.betas.map((_, i) => `beta${i}`);
    const i = names.indexOf(name);
    if (i >= 0) state.betas[i] = value;
  }
  changed({ body: group === "body" });
}

function defaults(specs) {
  return Object.fromEntries((specs || []).map((s) => [s.name, s.default]));
}

function selectType(type) {
  state.type = type;
  $("type").value = type;
  state.params = defaults(state.schema.types[type]?.params);
  sliders.build(state.schema, type);
  sliders.setValues("material", state.material);
  sliders.setValues("body", state.betas);
  state.simulated = null;
  $("view-simulated").disabled = true;
  $("sim-quality").hidden = true;
  $("sim-status").textContent = "";
  state.retarget = null;
  retargetStage.setCount(0);
  retargetStage.requestRender();
  $("retarget-results").replaceChildren();
  setModelVersion(state.schema.types[type]?.model_version ?? null);
  changed();
  requestMannequin(); // the type's model may frame sketches in its own window
}

/** Put a checked design (designfile.js's shape) on the sliders and drape it; `from` names it. */
function applyDesign(d, from) {
  if (d.type !== state.type) selectType(d.type);
  state.params = { ...defaults(state.schema.types[d.type]?.params), ...d.params };
  state.material = { ...defaults(state.schema.material), ...d.material };
  state.betas = [...d.betas];
  sliders.setValues("garment", state.params);
  sliders.setValues("material", state.material);
  sliders.setValues("body", state.betas);
  ["garment", "material", "body"].forEach((g) => sliders.unmark(g));
  changed({ body: true });
  const mv = d.model_version != null && state.modelVersion != null && d.model_version !== state.modelVersion;
  const note = mv ? ` (saved with model v${d.model_version}; this drape is model v${state.modelVersion}'s)` : "";
  setStatus(`Opened ${from}: a ${d.type}${note}.`, "ok");
}

async function openDesign(e) {
  const file = e.target.files && e.target.files[0];
  e.target.value = "";
  if (!file) return;
  activity.inflight++; // settled only once the file is read and its drape asked for
  try {
    applyDesign(await readDesignFile(file, state.schema), file.name);
  } catch (err) {
    reportError(err, "Open design");
  } finally {
    activity.inflight--;
  }
}

// ---------------------------------------------------------------- pattern view

function showPattern(svgText) {
  const host = $("pattern");
  const doc = new DOMParser().parseFromString(svgText, "image/svg+xml");
  const svg = doc.documentElement;
  if (!svg || svg.nodeName.toLowerCase() !== "svg" || doc.querySelector("parsererror")) {
    host.textContent = "The service sent a pattern this page cannot show (export it as SVG to look at it).";
    return;
  }
  svg.querySelectorAll("script, foreignObject").forEach((n) => n.remove());
  svg.querySelectorAll("*").forEach((n) => {
    for (const a of [...n.attributes]) if (/^on/i.test(a.name)) n.removeAttribute(a.name);
  });
  if (!svg.getAttribute("viewBox")) {
    const w = parseFloat(svg.getAttribute("width"));
    const h = parseFloat(svg.getAttribute("height"));
    if (w > 0 && h > 0) svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
  }
  svg.removeAttribute("width");
  svg.removeAttribute("height");
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  host.replaceChildren(document.importNode(svg, true));
}

// ---------------------------------------------------------------- sketch -> design

async function infer() {
  if (pad.isEmpty()) {
    setStatus("Draw a sketch on the canvas or upload a PNG/JPEG first.", "error");
    return;
  }
  const btn = $("infer");
  btn.disabled = true;
  setStatus(`Reading the sketch as a ${state.type}…`, "busy");
  try {
    const image = await pad.sketchBlob();
    const r = await api.sketch(state.type, image, { fit: $("fit-drawing").checked });
    state.inferred = r;
    const img = $("normalised-sketch");
    if (r.sketch_png_base64) {
      img.src = `data:image/png;base64,${r.sketch_png_base64}`;
      img.hidden = false;
      $("normalised-caption").textContent =
        r.framing === "fit"
          ? "What the model reads: your sketch, scaled to fill the window and redrawn at 224 px."
          : "What the model reads: your sketch at the canvas's scale (the mannequin's window), redrawn at 224 px.";
    }
    state.params = { ...defaults(state.schema.types[state.type]?.params), ...(r.params || {}) };
    if (r.material) state.material = { ...state.material, ...r.material };
    const betasChanged = Array.isArray(r.betas) && r.betas.some((b, i) => b !== state.betas[i]);
    if (Array.isArray(r.betas)) state.betas = [...r.betas];
    sliders.setValues("garment", state.params);
    sliders.setValues("material", state.material);
    sliders.setValues("body", state.betas);
    markNotRead();
    state.generation++;
    const gen = state.generation;
    if (r.mesh) {
      state.predicted = { ...toTypedMesh(r.mesh), generation: gen };
      setView("predicted");
      patternChannel(gen);
    } else {
      drapeChannel(gen);
    }
    if (r.model_version != null) setModelVersion(r.model_version);
    if (betasChanged || !state.body) requestBody();
    setStatus(
      `Inferred a ${r.type || state.type} from the sketch: the pattern; body shape and material are set too but not read from a front sketch (see their marks). Drag the sliders to refine.`,
      "ok",
    );
  } catch (err) {
    reportError(err, "Infer");
  } finally {
    btn.disabled = false;
  }
}

/** Body shape and material come back with every sketch answer, but a front line drawing does
 * not show them: say so next to their sliders until the designer sets them. */
function markNotRead() {
  const why =
    "A front sketch does not show this: the values came back with the sketch's answer, " +
    "but they are only about as accurate as the training set's mean. Set them yourself.";
  sliders.mark("body", "not read from the sketch", `Body shape: ${why}`);
  sliders.mark("material", "not read from the sketch", `Material (stretch, bending, shear): ${why}`);
}

// ---------------------------------------------------------------- simulate

let simToken = 0;

/** The simulation's report: status and quality figures first, the solver settings folded away. */
function showQuality(q) {
  renderQuality($("sim-quality"), q);
}

async function simulate() {
  const token = ++simToken;
  const gen = state.generation;
  const submitted = designJson();
  const btn = $("simulate");
  const prog = $("sim-progress");
  const label = $("sim-status");
  btn.disabled = true;
  prog.hidden = false;
  prog.removeAttribute("value");
  label.textContent = "submitting…";
  $("sim-quality").hidden = true;
  setStatus(`Simulating the ${state.type} on the body…`, "busy");
  try {
    const { id } = await api.simulate(design());
    let wait = 500;
    for (;;) {
      if (token !== simToken) return;
      const s = await api.simulation(id);
      const t = s.elapsed_s != null ? ` · ${Number(s.elapsed_s).toFixed(1)} s` : "";
      label.textContent = `${s.status}${t}`;
      label.dataset.status = s.status;
      if (s.status === "done") {
        state.simulated = { mesh: toTypedMesh(s.mesh), quality: s.quality || {}, generation: gen, id, design: submitted };
        prog.value = 1;
        prog.max = 1;
        $("view-simulated").disabled = false;
        showQuality(state.simulated.quality);
        setView("simulated");
        setStatus(`Simulated in ${Number(s.elapsed_s ?? 0).toFixed(1)} s; showing the simulated drape (toggle Predicted / Simulated).`, "ok");
        return;
      }
      if (s.status === "failed") {
        prog.hidden = true;
        setStatus(`Simulate: ${s.error || "the simulation failed"}`, "error");
        return;
      }
      await new Promise((r) => setTimeout(r, wait));
      wait = Math.min(2000, wait * 1.5);
    }
  } catch (err) {
    prog.hidden = true;
    label.textContent = "";
    reportError(err, "Simulate");
  } finally {
    if (token === simToken) btn.disabled = false;
  }
}

// ---------------------------------------------------------------- exports

function designJson() {
  return {
    type: state.type,
    params: { ...state.params },
    material: { ...state.material },
    betas: [...state.betas],
    model_version: state.modelVersion,
  };
}

async function currentPattern() {
  if (state.pattern && state.pattern.generation === state.generation) return state.pattern;
  const gen = state.generation;
  const r = await api.pattern(design());
  state.pattern = { svg: r.svg, dxf: r.dxf, generation: gen };
  return state.pattern;
}

async function exporting(what, fn, which = "") {
  try {
    await fn();
    setStatus(`Exported ${which ? `the ${which} drape as ` : ""}${what}.`, "ok");
  } catch (err) {
    reportError(err, `Export ${what}`);
  }
}

function wireExports() {
  $("export-obj").addEventListener("click", () =>
    exporting("OBJ", async () => {
      const m = shownGarment();
      if (!m) throw new Error("there is no garment to export yet");
      const which = shownKind();
      const d = which === "simulated" ? state.simulated.design : designJson();
      const header = `garment-ops ${which} ${d.type} drape\ndesign ${JSON.stringify(d)}`;
      download(objText(m, header), `${d.type}-${which}.obj`, "text/plain");
    }, shownKind()),
  );
  $("export-glb").addEventListener("click", () =>
    exporting("glTF", async () => {
      const sim = shownKind() === "simulated" ? state.simulated : null;
      const data = sim ? await api.simulationGlb(sim.id) : await api.drapeGlb(design());
      download(data, `${sim ? sim.design.type : state.type}-${sim ? "simulated" : "predicted"}.glb`, "model/gltf-binary");
    }, shownKind()),
  );
  $("export-svg").addEventListener("click", () =>
    exporting("SVG", async () => download((await currentPattern()).svg, `${state.type}-pattern.svg`, "image/svg+xml")),
  );
  $("export-dxf").addEventListener("click", () =>
    exporting("DXF", async () => download((await currentPattern()).dxf, `${state.type}-pattern.dxf`, "application/dxf")),
  );
  $("export-json").addEventListener("click", () =>
    exporting("JSON", async () => download(JSON.stringify(designJson(), null, 2), `${state.type}-design.json`, "application/json")),
  );
}

// ---------------------------------------------------------------- fabric

function applyFabric() {
  const t = state.texture;
  stage.setFabric(fabricTexture(t.name, t.tileCm), t.color);
  retargetStage.setFabric(fabricTexture(t.name, t.tileCm), t.color);
  interpStage.setFabric(fabricTexture(t.name, t.tileCm), t.color);
  document.querySelectorAll("#textures button").forEach((b) => {
    b.classList.toggle("active", b.dataset.texture === t.name);
    b.setAttribute("aria-checked", String(b.dataset.texture === t.name));
    b.style.backgroundImage = `url(${swatch(b.dataset.texture, t.color)})`;
  });
  $("tile-cm-value").textContent = `${t.tileCm} cm`;
}

function wireFabric() {
  const host = $("textures");
  for (const name of TEXTURES) {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "swatch";
    b.id = `texture-${name}`;
    b.dataset.texture = name;
    b.dataset.testid = `texture-${name}`;
    b.title = name;
    b.setAttribute("role", "radio");
    b.setAttribute("aria-label", name);
    b.addEventListener("click", () => {
      state.texture.name = name;
      applyFabric();
    });
    host.appendChild(b);
  }
  $("fabric-color").addEventListener("input", (e) => {
    state.texture.color = e.target.value;
    applyFabric();
  });
  $("tile-cm").addEventListener("input", (e) => {
    state.texture.tileCm = Number(e.target.value);
    applyFabric();
  });
  applyFabric();
}

// ---------------------------------------------------------------- start

function wire() {
  $("type").addEventListener("change", (e) => selectType(e.target.value));
  $("undo").addEventListener("click", () => pad.undo());
  $("clear").addEventListener("click", () => pad.clear());
  $("fit-drawing").addEventListener("change", (e) => pad.setMannequinVisible(!e.target.checked));
  $("infer").addEventListener("click", infer);
  $("sketch-file").addEventListener("change", async (e) => {
    const file = e.target.files && e.target.files[0];
    e.target.value = "";
    if (!file) return;
    const shown = await pad.setUpload(file);
    if (!shown) setStatus(`This browser cannot read ${file.name} as an image; sending it to the service anyway…`, "busy");
    await infer();
  });
  $("view-predicted").addEventListener("click", () => setView("predicted"));
  $("view-simulated").addEventListener("click", () => setView("simulated"));
  $("show-body").addEventListener("change", (e) => stage.showBodies(e.target.checked));
  $("reset-view").addEventListener("click", () => stage.frame());
  wireRetarget(retargetStage, { setStatus, reportError });
  $("simulate").addEventListener("click", simulate);
  $("open-design").addEventListener("change", openDesign);
  wireExports();
  wireFabric();
}

async function start() {
  wire();
  try {
    state.schema = await api.types();
  } catch (err) {
    reportError(err, "Loading the garment types");
    return;
  }
  const types = state.schema.types || {};
  const names = Object.keys(types);
  const sel = $("type");
  sel.replaceChildren(
    ...names.map((n) => {
      const o = document.createElement("option");
      o.value = n;
      o.textContent = types[n].loaded === false ? `${n} (no model)` : n;
      o.disabled = types[n].loaded === false;
      return o;
    }),
  );
  const first = names.find((n) => types[n].loaded !== false);
  if (!first) {
    setStatus("The service has no trained garment model loaded yet; try again once /readyz says ready.", "error");
    return;
  }
  state.material = defaults(state.schema.material);
  const nb = state.schema.body?.n_betas ?? 10;
  state.betas = new Array(nb).fill(0);
  selectType(first);
  requestBody();
  window.__garment.ready = true;
  setStatus("Draw the garment's outline and press Infer, or move the sliders.", "info");
}

start().catch((err) => reportError(err, "Starting the page"));

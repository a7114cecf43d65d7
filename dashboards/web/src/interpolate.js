// The interpolation view: two designs of one type (A and B), each drawn as a sketch, and
// the drape between them in the panel's own 3D view, following a slider t in [0, 1].
//
// The steps are fetched once per (A, B) pair (POST v1/interpolate: the model's latent codes
// of A and B mixed linearly and decoded, t = 0, 1/16, .., 1), with the bodies they stand on
// (POST v1/body per distinct body: A's, B's, and one wherever a step's decoded betas are
// BODY_SNAP away from those fetched); moving the slider only swaps meshes already in the
// page, so it never waits on the network. Every position shows a mesh the model decoded
// (the slider snaps to the steps; nothing is blended in the page).

import { Box3, Vector3 } from "three";

import { activity, api } from "./api.js";
import { readDesignFile } from "./designfile.js";
import { checksum, toTypedMesh } from "./state.js";

/** Steps fetched per pair: t = 0, 1/16, ..., 1. */
export const STEPS = 17;

const $ = (id) => document.getElementById(id);
const part = (d) => ({ params: d.params, material: d.material, betas: d.betas });
/** Bodies closer than this (every beta, in σ; well under a millimetre of skin) are shown as one. */
const BODY_SNAP = 0.05;
const short = (v) => String(Number(Number(v).toPrecision(3)));

/** The figure of one end (w = "a" | "b"): its sketch, caption, "= current" and "from file…". */
function buildEnd(w) {
  const W = w.toUpperCase();
  const el = (tag, props = {}, ...kids) => {
    const e = Object.assign(document.createElement(tag), props);
    if (props.testid) e.dataset.testid = props.testid;
    e.append(...kids);
    return e;
  };
  const img = el("img", { id: `interp-sketch-${w}`, testid: `interp-sketch-${w}`, alt: `design ${W} drawn as a sketch`, hidden: true });
  const cap = el("figcaption", { id: `interp-label-${w}`, className: "muted" }, `${W}: not set`);
  const set = el("button", { id: `interp-set-${w}`, testid: `interp-set-${w}`, type: "button", title: `Design ${W} is the design on the sliders now` }, `${W} = current`);
  const file = el("input", { id: `interp-file-${w}`, testid: `interp-file-${w}`, type: "file", accept: ".json,application/json" });
  const pick = el("label", { className: "button file-button", title: `Design ${W} from a saved design JSON` }, `${W} from file…`, file);
  $(`interp-end-${w}`).replaceChildren(img, cap, el("div", { className: "tools" }, set, pick));
}

export class Interpolation {
  /**
   * stage: the panel's Stage. current(): the design on the sliders {type, params, material,
   * betas}; schema(): the GET v1/types answer; onUse(design): put a design on the sliders.
   */
  constructor(stage, { current, schema, setStatus, reportError, onUse }) {
    this.stage = stage;
    this.current = current;
    this.schema = schema;
    this.setStatus = setStatus;
    this.reportError = reportError;
    this.onUse = onUse;
    this.ends = { a: null, b: null };
    this.steps = null; // [{t, type, params, material, betas, mesh: typed, body: index into bodies}]
    this.bodies = []; // [{betas, mesh: typed}] of the current pair
    this.index = 0;
    this.version = 0; // bumped whenever the view shows another mesh
    this.token = 0;
    this.sketchTokens = { a: 0, b: 0 };
    this.slider = $("interp-t");
    this.slider.max = String(STEPS - 1);
    this.slider.addEventListener("input", () => this.show(Number(this.slider.value)));
    for (const w of ["a", "b"]) {
      buildEnd(w);
      $(`interp-set-${w}`).addEventListener("click", () => this.setEnd(w, this.current(), "the current design"));
      $(`interp-file-${w}`).addEventListener("change", async (e) => {
        const file = e.target.files && e.target.files[0];
        e.target.value = "";
        if (!file) return;
        activity.inflight++; // the page is settled once the file is read and its requests are out
        try {
          this.setEnd(w, await readDesignFile(file, this.schema()), file.name);
        } catch (err) {
          this.reportError(err, `Interpolate: ${w.toUpperCase()} from a file`);
        } finally {
          activity.inflight--;
        }
      });
    }
    $("interp-use").addEventListener("click", () => {
      const s = this.steps && this.steps[this.index];
      if (s) this.onUse({ type: s.type, params: s.params, material: s.material, betas: s.betas }, `the design at t = ${short(s.t)}`);
    });
  }

  /** Set end `w` ("a" | "b") to a design; `from` says where it came from (for the caption). */
  setEnd(w, d, from) {
    if (!d.type) {
      this.setStatus("Interpolate: the page has not loaded the garment types yet.", "error");
      return;
    }
    this.ends[w] = { type: d.type, params: { ...d.params }, material: { ...d.material }, betas: [...d.betas] };
    const specs = this.schema()?.types?.[d.type]?.params || [];
    const summary = specs.map((s) => `${s.name.replaceAll("_", " ")} ${short(d.params[s.name])}`).join(" · ");
    $(`interp-label-${w}`).textContent = `${w.toUpperCase()}: a ${d.type} (${from}) — ${summary}`;
    this.loadSketch(w);
    if (this.ends.a && this.ends.b) this.load();
    else this.setStatus(`Interpolate: ${w.toUpperCase()} is set; set ${w === "a" ? "B" : "A"} too.`, "info");
  }

  async loadSketch(w) {
    const token = ++this.sketchTokens[w];
    const img = $(`interp-sketch-${w}`);
    img.classList.add("loading");
    try {
      const r = await api.drapeSketch(this.ends[w]);
      if (token !== this.sketchTokens[w]) return;
      img.src = `data:image/png;base64,${r.sketch_png_base64}`;
      img.hidden = false;
    } catch (err) {
      if (token === this.sketchTokens[w]) this.reportError(err, `Interpolate: the sketch of ${w.toUpperCase()}`);
    } finally {
      if (token === this.sketchTokens[w]) img.classList.remove("loading");
    }
  }

  async load() {
    const { a, b } = this.ends;
    const token = ++this.token;
    this.slider.disabled = true;
    $("interp-use").disabled = true;
    if (a.type !== b.type) {
      this.steps = null;
      this.setStatus(`Interpolate: A is a ${a.type} and B a ${b.type}; the drape between two designs needs two of one type.`, "error");
      return;
    }
    this.setStatus(`Interpolating between two ${a.type} designs…`, "busy");
    try {
      const r = await api.interpolate(a.type, part(a), part(b), STEPS);
      if (token !== this.token) return;
      const steps = r.steps.map((s) => ({
        t: s.t, type: a.type, params: s.params, material: s.material, betas: s.betas, mesh: toTypedMesh(s.mesh),
      }));
      // the ends stand on A's and B's own bodies; a step between on the nearest body fetched
      // within BODY_SNAP of its decoded betas, else on its own
      const bodies = [a.betas, b.betas];
      const far = (x, y) => x.reduce((m, v, i) => Math.max(m, Math.abs(v - y[i])), 0);
      steps.forEach((s, i) => {
        if (i === 0 || i === steps.length - 1) {
          s.body = i === 0 ? 0 : 1;
          return;
        }
        let best = -1;
        bodies.forEach((bb, k) => {
          if (far(s.betas, bb) <= BODY_SNAP && (best < 0 || far(s.betas, bb) < far(s.betas, bodies[best]))) best = k;
        });
        s.body = best >= 0 ? best : bodies.push(s.betas) - 1;
      });
      const meshes = await Promise.all(bodies.map((bb) => api.body(bb)));
      if (token !== this.token) return;
      this.bodies = meshes.map((m, k) => ({ betas: bodies[k], mesh: toTypedMesh(m.mesh) }));
      this.steps = steps;
      this.slider.disabled = false;
      $("interp-use").disabled = false;
      this.show(Number(this.slider.value));
      this.frameAll();
      this.setStatus(`Interpolated: ${steps.length} steps from A (t = 0) to B (t = 1); drag the slider.`, "ok");
    } catch (err) {
      if (token === this.token) this.reportError(err, "Interpolate");
    }
  }

  /** Frame the camera on every step's garment (with a margin), so it stays put while t moves. */
  frameAll() {
    const box = new Box3();
    const p = new Vector3();
    for (const s of this.steps) {
      const v = s.mesh.vertices;
      for (let i = 0; i < v.length; i += 3) box.expandByPoint(p.set(v[i], v[i + 1], v[i + 2]));
    }
    box.expandByVector(new Vector3(0.1, 0.1, 0.15));
    this.stage.frameBox(box);
  }

  /** Show step i (0 .. STEPS-1): its drape on its body; no request. */
  show(i) {
    if (!this.steps) return;
    this.index = Math.max(0, Math.min(this.steps.length - 1, Math.round(i)));
    const s = this.steps[this.index];
    this.stage.setBody(0, this.bodies[s.body].mesh);
    this.stage.setGarment(0, s.mesh);
    this.version++;
    const specs = this.schema()?.types?.[s.type]?.params || [];
    $("interp-t-value").textContent = `t = ${s.t.toFixed(3)}`;
    $("interp-info").textContent = specs.map((p) => `${p.name.replaceAll("_", " ")} ${short(s.params[p.name])} ${p.unit || ""}`.trim()).join(" · ");
  }

  /** For tests (window.__garment.interp). */
  hook() {
    const view = this;
    return {
      get index() {
        return view.index;
      },
      get count() {
        return view.steps ? view.steps.length : 0;
      },
      get version() {
        return view.version;
      },
      /** How many bodies the pair's steps stand on. */
      get bodies() {
        return view.bodies.length;
      },
      /** The shown step's vertices, flat [x, y, z, ...] metres. */
      vertices() {
        return view.steps ? Array.from(view.steps[view.index].mesh.vertices) : [];
      },
      checksum() {
        return view.steps ? checksum(view.steps[view.index].mesh.vertices) : 0;
      },
    };
  }
}

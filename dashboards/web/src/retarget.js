// The retarget panel: the design fitted to three other bodies (presets or random), shown
// side by side in its own stage, each listed with its style distance against that of
// simply copying the parameters (POST v1/retarget).

import { api } from "./api.js";
import { design, state, toTypedMesh } from "./state.js";

const $ = (id) => document.getElementById(id);

/** Three preset bodies, as fractions of the betas' bound: taller/larger, smaller, another shape. */
const PRESET_TARGETS = [
  [0.8, 0, 0, 0, 0, 0, 0, 0, 0, 0],
  [-0.8, 0, 0, 0, 0, 0, 0, 0, 0, 0],
  [0, 0.8, -0.4, 0, 0, 0, 0, 0, 0, 0],
];

function presetTargets() {
  const bound = state.schema.body?.bound ?? 1;
  const n = state.betas.length;
  return PRESET_TARGETS.map((b) => Array.from({ length: n }, (_, i) => Number(((b[i] ?? 0) * bound).toFixed(3))));
}

function randomTargets() {
  const bound = state.schema.body?.bound ?? 2.5;
  const n = state.schema.body?.n_betas ?? 10;
  const gauss = () => Math.sqrt(-2 * Math.log(1 - Math.random())) * Math.cos(2 * Math.PI * Math.random());
  // N(0, 1) in units of half the bound, clipped into the valid box
  return [0, 1, 2].map(() => Array.from({ length: n }, () => Math.max(-bound, Math.min(bound, Number((0.5 * bound * gauss()).toFixed(3))))));
}

async function retarget(targets, stage, { setStatus, reportError }) {
  const btn = $("retarget");
  btn.disabled = true;
  setStatus(`Retargeting the ${state.type} to ${targets.length} bodies…`, "busy");
  try {
    const r = await api.retarget(design(), targets);
    const results = r.results || [];
    const bodies = await Promise.all(results.map((res) => api.body(res.betas)));
    state.retarget = results;
    stage.setCount(results.length);
    results.forEach((res, i) => {
      stage.setBody(i, toTypedMesh(bodies[i].mesh));
      stage.setGarment(i, toTypedMesh(res.mesh));
    });
    stage.frame();
    const list = $("retarget-results");
    list.replaceChildren(
      ...results.map((res, i) => {
        const li = document.createElement("li");
        li.dataset.testid = `retarget-result-${i}`;
        const d = Number(res.style_distance);
        const n = Number(res.naive_style_distance);
        const big = res.betas
          .map((b, k) => [k, b])
          .filter(([, b]) => Math.abs(b) >= 0.2 * (state.schema.body?.bound ?? 1))
          .map(([k, b]) => `β${k} ${b > 0 ? "+" : ""}${b.toFixed(2)}`)
          .join(", ");
        const better = Number.isFinite(d) && Number.isFinite(n) ? (d <= n ? "keeps the style better than" : "keeps the style less well than") : "vs";
        const head = document.createElement("strong");
        head.textContent = `Body ${i + 1}`;
        const span = document.createElement("span");
        const f = (x) => (Number.isFinite(x) ? (Math.abs(x) < 1e-3 && x !== 0 ? x.toExponential(1) : x.toFixed(3)) : "–");
        span.textContent = ` (${big || "mean body"}): style distance ${f(d)} ${better} copying the parameters (${f(n)})`;
        li.append(head, span);
        return li;
      }),
    );
    $("retarget-hint").hidden = results.length > 0;
    setStatus(`Retargeted to ${results.length} bodies (left to right as listed).`, "ok");
  } catch (err) {
    reportError(err, "Retarget");
  } finally {
    btn.disabled = false;
  }
}

/** Wire the Retarget buttons to `stage` (the panel's own Stage); messages go through setStatus / reportError. */
export function wireRetarget(stage, report) {
  $("retarget").addEventListener("click", () => retarget(presetTargets(), stage, report));
  $("retarget-shuffle").addEventListener("click", () => retarget(randomTargets(), stage, report));
}

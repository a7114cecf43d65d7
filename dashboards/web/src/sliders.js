// The slider panel: one range input per garment parameter (of the chosen type), per
// material parameter (log-scale where the schema says "log") and per body beta.
// Each input carries data-group ("garment" | "material" | "body") and data-param (its
// name); its title is the parameter's meaning. Values are in the units of /v1/types.

const STEPS = 1000;

function fmt(v) {
  if (!Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return String(Number(v.toPrecision(3)));
}

export class Sliders {
  /** onInput(group, name, value): called while a slider moves. */
  constructor(container, onInput) {
    this.container = container;
    this.onInput = onInput;
    this.inputs = new Map(); // "group/name" -> {input, output, spec}
  }

  /** Rebuild for the schema of /v1/types and the garment type. */
  build(schema, type) {
    this.container.replaceChildren();
    this.inputs.clear();
    const tspec = schema.types[type];
    this.section("garment", `${type} pattern`, tspec ? tspec.params : [], true);
    this.section("material", "material", schema.material || [], false);
    const b = schema.body || { n_betas: 10, bound: 2.5 };
    const names = b.names || Array.from({ length: b.n_betas }, (_, i) => `beta${i}`);
    const betaSpecs = names.map((name, i) => ({
      name,
      low: -b.bound,
      high: b.bound,
      default: 0,
      unit: "σ",
      doc: `body shape coefficient ${i} (population standard deviations; the mean body is 0)`,
    }));
    this.section("body", "body shape", betaSpecs, false);
  }

  section(group, title, specs, open) {
    const det = document.createElement("details");
    det.className = "slider-group";
    det.dataset.group = group;
    det.open = open || group === "body" || group === "material";
    const sum = document.createElement("summary");
    sum.textContent = title;
    const reset = document.createElement("button");
    reset.type = "button";
    reset.className = "small";
    reset.textContent = "defaults";
    reset.dataset.testid = `reset-${group}`;
    reset.id = `reset-${group}`;
    reset.title = `Set every ${title} slider to its default`;
    reset.addEventListener("click", (e) => {
      e.preventDefault();
      this.unmark(group);
      for (const s of specs) {
        this.setValue(group, s.name, s.default);
        this.onInput(group, s.name, s.default, true);
      }
    });
    const mark = document.createElement("span");
    mark.className = "not-read";
    mark.id = `not-read-${group}`;
    mark.dataset.testid = `not-read-${group}`;
    mark.hidden = true;
    sum.append(mark, reset);
    det.appendChild(sum);
    for (const s of specs) det.appendChild(this.row(group, s));
    this.container.appendChild(det);
  }

  row(group, spec) {
    const row = document.createElement("label");
    row.className = "slider-row";
    row.title = spec.doc ? `${spec.doc} [${fmt(spec.low)} … ${fmt(spec.high)} ${spec.unit || ""}]` : spec.name;
    const name = document.createElement("span");
    name.className = "slider-name";
    name.textContent = spec.name.replaceAll("_", " ");
    const input = document.createElement("input");
    input.type = "range";
    input.dataset.group = group;
    input.dataset.param = spec.name;
    input.dataset.testid = `slider-${group}-${spec.name}`;
    input.id = `slider-${group}-${spec.name}`;
    const log = !!spec.log && spec.low > 0;
    const lo = log ? Math.log10(spec.low) : spec.low;
    const hi = log ? Math.log10(spec.high) : spec.high;
    input.min = String(lo);
    input.max = String(hi);
    input.step = String((hi - lo) / STEPS);
    input.dataset.log = log ? "1" : "0";
    input.setAttribute("aria-label", `${spec.name} (${spec.unit || ""})`);
    const output = document.createElement("output");
    output.className = "slider-value";
    const unit = document.createElement("span");
    unit.className = "slider-unit";
    unit.textContent = spec.unit || "";
    row.append(name, input, output, unit);
    const entry = { input, output, spec, log };
    this.inputs.set(`${group}/${spec.name}`, entry);
    this.setValue(group, spec.name, spec.default);
    input.addEventListener("input", () => {
      this.unmark(group); // the designer's own value now
      const v = this.valueOf(entry);
      output.textContent = fmt(v);
      this.onInput(group, spec.name, v, false);
    });
    return row;
  }

  /** Label a group's values as not read from the sketch (text on the badge, tooltip on hover). */
  mark(group, text, tooltip) {
    const el = this.container.querySelector(`#not-read-${group}`);
    if (!el) return;
    el.textContent = text;
    el.title = tooltip;
    el.hidden = false;
  }

  unmark(group) {
    const el = this.container.querySelector(`#not-read-${group}`);
    if (el) el.hidden = true;
  }

  valueOf(entry) {
    const x = Number(entry.input.value);
    const v = entry.log ? 10 ** x : x;
    // The slider's steps may land a hair outside the range: keep values valid.
    return Math.min(entry.spec.high, Math.max(entry.spec.low, v));
  }

  setValue(group, name, value) {
    const e = this.inputs.get(`${group}/${name}`);
    if (!e || !Number.isFinite(value)) return;
    e.input.value = String(e.log ? Math.log10(value) : value);
    e.output.textContent = fmt(value);
  }

  setValues(group, values) {
    if (Array.isArray(values)) {
      const b = [...this.inputs.entries()].filter(([k]) => k.startsWith(`${group}/`));
      b.forEach(([, e], i) => this.setValue(group, e.spec.name, values[i]));
    } else {
      for (const [k, v] of Object.entries(values || {})) this.setValue(group, k, v);
    }
  }
}

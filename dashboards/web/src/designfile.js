// A saved design file (what the JSON export writes: {type, params, material, betas,
// model_version}) read back and checked against GET v1/types before anything is applied,
// so a wrong file is refused with one sentence and the current design stays as it was.

export class DesignFileError extends Error {
  constructor(message) {
    super(message);
    this.name = "DesignFileError";
  }
}

const fmt = (x) => String(Number(Number(x).toPrecision(4)));

function group(values, specs, what, name) {
  if (values == null) return {};
  if (typeof values !== "object" || Array.isArray(values)) {
    throw new DesignFileError(`${name}: "${what}" must be an object of name -> number, not ${Array.isArray(values) ? "a list" : typeof values}.`);
  }
  const byName = new Map(specs.map((s) => [s.name, s]));
  const out = {};
  for (const [k, v] of Object.entries(values)) {
    const s = byName.get(k);
    if (!s) throw new DesignFileError(`${name}: unknown ${what} parameter "${k}" (known: ${[...byName.keys()].join(", ")}).`);
    if (typeof v !== "number" || !Number.isFinite(v)) throw new DesignFileError(`${name}: ${what}.${k} is ${JSON.stringify(v)}, not a number.`);
    if (v < s.low || v > s.high) {
      throw new DesignFileError(`${name}: ${what}.${k} = ${fmt(v)} is outside its range ${fmt(s.low)} … ${fmt(s.high)} ${s.unit || ""}`.trimEnd() + ".");
    }
    out[k] = v;
  }
  return out;
}

/**
 * text: the file's contents; schema: the GET v1/types answer; name: the file's name (for
 * messages). Returns {type, params, material, betas, model_version} with every parameter of
 * the type (missing ones at their defaults), or throws DesignFileError with what is wrong.
 */
export function parseDesign(text, schema, name = "the file") {
  let doc;
  try {
    doc = JSON.parse(text);
  } catch (err) {
    throw new DesignFileError(`${name} is not JSON (${err.message}); open a design saved with Export → JSON.`);
  }
  if (!doc || typeof doc !== "object" || Array.isArray(doc)) {
    throw new DesignFileError(`${name} is not a design: expected an object {type, params, material, betas} as Export → JSON writes it.`);
  }
  const types = schema?.types || {};
  if (typeof doc.type !== "string") {
    throw new DesignFileError(`${name} is not a design: it has no garment "type" (expected {type, params, material, betas} as Export → JSON writes it).`);
  }
  const t = types[doc.type];
  if (!t) throw new DesignFileError(`${name} is a design of type "${doc.type}", which this service does not know (known: ${Object.keys(types).join(", ")}).`);
  if (t.loaded === false) throw new DesignFileError(`${name} is a ${doc.type}, but the service has no ${doc.type} model loaded.`);

  const defaults = (specs) => Object.fromEntries((specs || []).map((s) => [s.name, s.default]));
  const params = { ...defaults(t.params), ...group(doc.params, t.params || [], "params", name) };
  const material = { ...defaults(schema.material), ...group(doc.material, schema.material || [], "material", name) };

  const nb = schema.body?.n_betas ?? 10;
  const bound = schema.body?.bound ?? Infinity;
  let betas = new Array(nb).fill(0);
  if (doc.betas != null) {
    if (!Array.isArray(doc.betas) || doc.betas.length !== nb) {
      throw new DesignFileError(`${name}: "betas" must be a list of ${nb} numbers (the body shape), not ${JSON.stringify(doc.betas).slice(0, 40)}.`);
    }
    doc.betas.forEach((b, i) => {
      if (typeof b !== "number" || !Number.isFinite(b)) throw new DesignFileError(`${name}: betas[${i}] is ${JSON.stringify(b)}, not a number.`);
      if (Math.abs(b) > bound) throw new DesignFileError(`${name}: betas[${i}] = ${fmt(b)} is outside ±${fmt(bound)}.`);
    });
    betas = [...doc.betas];
  }
  const mv = doc.model_version;
  return { type: doc.type, params, material, betas, model_version: mv == null ? null : mv };
}

/** A File's text, or a DesignFileError saying it cannot be read. */
export async function readDesignFile(file, schema) {
  if (file.size > 1 << 20) throw new DesignFileError(`${file.name} is ${(file.size / 2 ** 20).toFixed(1)} MiB: not a saved design (those are under 2 KiB).`);
  let text;
  try {
    text = await file.text();
  } catch (err) {
    throw new DesignFileError(`${file.name} cannot be read (${err?.message || err}).`);
  }
  return parseDesign(text, schema, file.name);
}

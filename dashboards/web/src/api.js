// Every request of the page goes through this module.
//
// URLs are relative ("v1/drape"), so the page works wherever the service mounts it,
// from the same origin as the API. Errors become ApiError with the service's
// {"detail": ...} as one readable sentence.

export class ApiError extends Error {
  constructor(message, status = 0) {
    super(message);
    this.name = "ApiError";
    this.status = status;
  }
}

/** One sentence from FastAPI's detail: a string, or a list of pydantic errors. */
export function formatDetail(detail) {
  if (detail == null) return "";
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail
      .map((e) => {
        if (e && typeof e === "object") {
          const loc = Array.isArray(e.loc) ? e.loc.filter((p) => p !== "body").join(".") : "";
          return loc ? `${loc}: ${e.msg ?? JSON.stringify(e)}` : (e.msg ?? JSON.stringify(e));
        }
        return String(e);
      })
      .join("; ");
  }
  if (typeof detail === "object" && detail.msg) return String(detail.msg);
  return JSON.stringify(detail);
}

async function errorFrom(response) {
  let text = "";
  try {
    text = await response.text();
  } catch {
    /* body unreadable: fall back to the status line */
  }
  let message = "";
  try {
    message = formatDetail(JSON.parse(text).detail);
  } catch {
    message = text && text.length < 300 && !text.trim().startsWith("<") ? text.trim() : "";
  }
  if (!message) message = `${response.status} ${response.statusText || "error"}`;
  return new ApiError(message, response.status);
}

/** Requests in flight (tests wait for 0). */
export const activity = { inflight: 0 };

/**
 * request("POST", "v1/drape", {json}) -> parsed JSON (or a Blob with as: "blob").
 * opts: json (object body), form (FormData), query (object), signal, as ("json"|"blob").
 */
export async function request(method, path, opts = {}) {
  const { json, form, query, signal, as = "json" } = opts;
  let url = path;
  if (query) {
    const q = new URLSearchParams(Object.entries(query).filter(([, v]) => v != null));
    if ([...q].length) url += `?${q}`;
  }
  const init = { method, signal, headers: {} };
  if (json !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(json);
  } else if (form !== undefined) {
    init.body = form;
  }
  activity.inflight++;
  try {
    let response;
    try {
      response = await fetch(url, init);
    } catch (err) {
      if (err && err.name === "AbortError") throw err;
      throw new ApiError(`Cannot reach the garment service (${method} ${path}): ${err?.message || err}.`);
    }
    if (!response.ok) throw await errorFrom(response);
    if (as === "blob") return await response.blob();
    try {
      return await response.json();
    } catch {
      throw new ApiError(`The service sent an unreadable answer to ${method} ${path}.`, response.status);
    }
  } finally {
    activity.inflight--;
  }
}

export const api = {
  types: () => request("GET", "v1/types"),
  ready: () => request("GET", "readyz"),
  body: (betas, signal) => request("POST", "v1/body", { json: { betas }, signal }),
  /** The body's frontal outline in the sketch window (the canvas's mannequin), as `type`'s model frames sketches. */
  silhouette: (betas, type, signal) =>
    request("GET", "v1/body/silhouette", { query: { betas: betas.map((b) => Number(b).toFixed(6)).join(","), type }, signal }),
  /** image: a Blob or File, sent as multipart field "image"; fit: frame a scale-free drawing into the window. */
  sketch: (type, image, { fit = false, signal } = {}) => {
    const form = new FormData();
    form.append("image", image, image.name || "sketch.png");
    return request("POST", "v1/sketch", { query: { type, fit: fit ? "true" : null }, form, signal });
  },
  drape: (design, signal) => request("POST", "v1/drape", { json: design, signal }),
  drapeGlb: (design) => request("POST", "v1/drape", { json: design, query: { format: "glb" }, as: "blob" }),
  pattern: (design, signal) => request("POST", "v1/pattern", { json: design, signal }),
  /** The design's predicted drape drawn as a front sketch by the training sketches' renderer. */
  drapeSketch: (design, signal) => request("POST", "v1/drape/sketch", { json: design, signal }),
  /** a, b: {params, material, betas} of one type; the answer's steps run t = 0 (a) .. 1 (b). */
  interpolate: (type, a, b, steps, signal) => request("POST", "v1/interpolate", { json: { type, a, b, steps }, signal }),
  retarget: (design, targets) => request("POST", "v1/retarget", { json: { ...design, targets } }),
  simulate: (design) => request("POST", "v1/simulate", { json: design }),
  simulation: (id) => request("GET", `v1/simulate/${encodeURIComponent(id)}`),
  simulationGlb: (id) => request("GET", `v1/simulate/${encodeURIComponent(id)}`, { query: { format: "glb" }, as: "blob" }),
};

/**
 * A request channel that keeps at most one request in flight and runs only the newest
 * of the requests asked for meanwhile, so dragging a slider never queues a backlog.
 * run(args) -> Promise resolving when that args' request has completed or been skipped.
 * `fn(args, signal)` does the work; `onError(err)` reports failures.
 */
export function latestOnly(fn, onError, { delayMs = 0 } = {}) {
  let pending = null;
  let busy = false;
  let waiters = [];

  async function pump() {
    busy = true;
    activity.inflight++;
    while (pending) {
      if (delayMs) await new Promise((r) => setTimeout(r, delayMs));
      const args = pending.args;
      pending = null;
      const done = waiters;
      waiters = [];
      try {
        await fn(args);
      } catch (err) {
        if (!(err && err.name === "AbortError")) onError(err);
      }
      done.forEach((w) => w());
    }
    busy = false;
    activity.inflight--;
  }

  return function run(args) {
    pending = { args };
    const p = new Promise((resolve) => waiters.push(resolve));
    if (!busy) pump();
    return p;
  };
}

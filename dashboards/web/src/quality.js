// The simulation's report as tables: status and quality figures first, the solver settings
// (and anything else the service adds) folded away under a <details>.

/** Fill ``host`` with the report ``q`` (the simulation's JSON); hides it when empty. */
export function renderQuality(host, q) {
  host.replaceChildren();
  const main = [];
  const rest = [];
  const value = (v) =>
    typeof v === "number" ? String(Number(v.toPrecision(4))) : Array.isArray(v) ? `${v.length} entries` : String(v);
  const walk = (obj, prefix, into) => {
    for (const [k, v] of Object.entries(obj || {})) {
      if (v === null || v === "" || (Array.isArray(v) && v.length === 0)) continue;
      const key = prefix ? `${prefix} ${k}` : k;
      if (v && typeof v === "object" && !Array.isArray(v)) walk(v, key, into);
      else into.push([key, v]);
    }
  };
  // top-level scalars that say how it went; the quality object; everything else folded
  for (const [k, v] of Object.entries(q || {})) {
    if (v === null || v === "") continue;
    if (k === "quality" && v && typeof v === "object") walk(v, "", main);
    else if (v && typeof v === "object" && !Array.isArray(v)) walk(v, k, rest);
    else if (["status", "reason", "reason_text", "message", "frames", "sim_time_s", "seconds", "attempts"].includes(k)) main.push([k, v]);
    else rest.push([k, v]);
  }
  const table = (rows) => {
    const t = document.createElement("table");
    t.className = "quality";
    for (const [k, v] of rows) {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      th.textContent = k.replaceAll("_", " ");
      const td = document.createElement("td");
      td.textContent = value(v);
      tr.append(th, td);
      t.appendChild(tr);
    }
    return t;
  };
  host.appendChild(table(main));
  if (rest.length) {
    const det = document.createElement("details");
    const sum = document.createElement("summary");
    sum.textContent = `settings and more (${rest.length})`;
    det.append(sum, table(rest));
    host.appendChild(det);
  }
  host.hidden = main.length + rest.length === 0;
}

// Build: bundle src/main.js (three.js + the page, CSS imported from it) into
// dist/assets/app.js and dist/assets/app.css, and write dist/index.html pointing at
// them with a content hash against stale caches. `node build.mjs --watch` rebuilds on change.
import { createHash } from "node:crypto";
import { mkdirSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import * as esbuild from "esbuild";

const root = dirname(fileURLToPath(import.meta.url));
const dist = join(root, "dist");
const watch = process.argv.includes("--watch");

const writeHtml = {
  name: "index-html",
  setup(build) {
    build.onEnd((result) => {
      if (result.errors.length) return;
      const hash = createHash("sha256");
      for (const f of ["app.js", "app.css"]) hash.update(readFileSync(join(dist, "assets", f)));
      const html = readFileSync(join(root, "index.html"), "utf8").replaceAll("__BUILD__", hash.digest("hex").slice(0, 12));
      writeFileSync(join(dist, "index.html"), html);
      const kb = (f) => (readFileSync(join(dist, "assets", f)).length / 1024).toFixed(0);
      console.log(`dist/index.html, dist/assets/app.js (${kb("app.js")} KiB), dist/assets/app.css (${kb("app.css")} KiB)`);
    });
  },
};

rmSync(dist, { recursive: true, force: true });
mkdirSync(join(dist, "assets"), { recursive: true });
const options = {
  entryPoints: { app: join(root, "src", "main.js") },
  outdir: join(dist, "assets"),
  bundle: true,
  format: "esm",
  target: ["es2020", "chrome100", "firefox100", "safari15"],
  minify: !watch,
  sourcemap: watch ? "inline" : false,
  legalComments: "none",
  logLevel: "warning",
  plugins: [writeHtml],
};
if (watch) {
  const ctx = await esbuild.context(options);
  await ctx.watch();
  console.log("watching src/ ...");
} else {
  await esbuild.build(options);
}

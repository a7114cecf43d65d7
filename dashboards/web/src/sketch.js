// The sketch panel: a white canvas drawn with pointer events (mouse, pen, touch),
// undo and clear, or an uploaded PNG/JPEG. `sketchBlob()` gives what "Infer" sends.
//
// Under the strokes the canvas shows the mannequin: the current body's frontal silhouette
// (GET v1/body/silhouette) at exactly the scale and position at which the service reads a
// drawing (the canvas's longer side spans the sketch window, centred), so a stroke over the
// mannequin's hip lands where a rendered sketch of a garment at that hip would. The
// mannequin is only shown: what "Infer" sends is drawn without it.

const STROKE_CSS_PX = 3;
/** The mannequin's fill and outline: light grey, well above the service's ink threshold. */
export const MANNEQUIN_FILL = "#ececec";
export const MANNEQUIN_LINE = "#d2d2d2";

export class SketchPad {
  /** canvas: the #sketch-canvas element; onChange(): called after each stroke / clear / undo / upload. */
  constructor(canvas, onChange) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.strokes = []; // [{points: [[x, y, pressure]], width}]
    this.current = null;
    this.upload = null; // {file, image|null}: the uploaded file, sent as is
    this.mannequin = null; // {size, polygons: [[[col, row]]]} in sketch-image pixels, or null
    this.showMannequin = true;
    this.onChange = onChange;
    this.redraw();

    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("pointercancel", (e) => this.up(e));
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  }

  /** Canvas pixels per CSS pixel (the canvas is drawn at its own resolution). */
  scale() {
    const r = this.canvas.getBoundingClientRect();
    return r.width > 0 ? this.canvas.width / r.width : 1;
  }

  point(e) {
    const r = this.canvas.getBoundingClientRect();
    const s = this.canvas.width / (r.width || 1);
    const pressure = e.pointerType === "pen" && e.pressure > 0 ? e.pressure : 0.5;
    return [(e.clientX - r.left) * s, (e.clientY - r.top) * (this.canvas.height / (r.height || 1)), pressure];
  }

  down(e) {
    if (e.button !== undefined && e.button > 0) return;
    e.preventDefault();
    try {
      this.canvas.setPointerCapture(e.pointerId); // keep the stroke when the pointer leaves the canvas
    } catch {
      /* no active pointer (synthetic events): draw without capture */
    }
    if (this.upload) {
      // Drawing over an upload: the upload becomes the background of the drawing.
      this.upload = { ...this.upload, baked: true };
    }
    this.current = { points: [this.point(e)], width: STROKE_CSS_PX * this.scale(), pen: e.pointerType === "pen" };
    this.strokes.push(this.current);
    this.redraw();
  }

  move(e) {
    if (!this.current) return;
    e.preventDefault();
    const events = e.getCoalescedEvents ? e.getCoalescedEvents() : [e];
    for (const ev of events.length ? events : [e]) this.current.points.push(this.point(ev));
    this.redraw();
  }

  up(e) {
    if (!this.current) return;
    try {
      this.canvas.releasePointerCapture(e.pointerId);
    } catch {
      /* not captured */
    }
    const single = this.current.points.length === 1;
    if (single) this.current.points.push([...this.current.points[0]]);
    this.current = null;
    this.redraw();
    this.onChange?.();
  }

  undo() {
    if (this.strokes.length) this.strokes.pop();
    else this.upload = null;
    this.redraw();
    this.onChange?.();
  }

  clear() {
    this.strokes = [];
    this.upload = null;
    this.redraw();
    this.onChange?.();
  }

  isEmpty() {
    return this.strokes.length === 0 && !this.upload;
  }

  /** Show an uploaded file (when the browser can decode it) and keep the file to send as is. */
  async setUpload(file) {
    this.strokes = [];
    let image = null;
    try {
      image = await createImageBitmap(file);
    } catch {
      image = null; // not decodable here: still sent, so the service says what is wrong
    }
    this.upload = { file, image, baked: false };
    this.redraw();
    this.onChange?.();
    return image !== null;
  }

  /** The body's silhouette from GET v1/body/silhouette ({size, polygons}), or null for none. */
  setMannequin(silhouette) {
    this.mannequin = silhouette && Array.isArray(silhouette.polygons) ? silhouette : null;
    this.redraw();
  }

  setMannequinVisible(on) {
    this.showMannequin = !!on;
    this.redraw();
  }

  redraw() {
    this.paint(this.ctx, this.showMannequin);
  }

  /** Sketch-image pixels -> canvas pixels: the canvas's longer side spans the window, centred
   * (the inverse of what the service does with an uploaded canvas). */
  toCanvas(size) {
    const { width: w, height: h } = this.canvas;
    const k = Math.max(w, h) / size;
    return [k, (w - k * size) / 2, (h - k * size) / 2];
  }

  paintMannequin(ctx) {
    const m = this.mannequin;
    if (!m || !m.polygons.length) return;
    const [k, ox, oy] = this.toCanvas(m.size || 224);
    ctx.beginPath();
    for (const poly of m.polygons) {
      poly.forEach(([c, r], i) => (i ? ctx.lineTo(ox + k * c, oy + k * r) : ctx.moveTo(ox + k * c, oy + k * r)));
      ctx.closePath();
    }
    ctx.fillStyle = MANNEQUIN_FILL;
    ctx.fill("evenodd");
    ctx.strokeStyle = MANNEQUIN_LINE;
    ctx.lineWidth = 1.5;
    ctx.stroke();
  }

  /** White, the mannequin (when asked), the upload, the strokes: onto any 2D context of the canvas's size. */
  paint(ctx, withMannequin) {
    const { canvas } = this;
    ctx.save();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (withMannequin) this.paintMannequin(ctx);
    if (this.upload?.image) {
      const im = this.upload.image;
      const k = Math.min(canvas.width / im.width, canvas.height / im.height);
      const w = im.width * k;
      const h = im.height * k;
      // multiplied onto the page, so the mannequin shows through the scan's white paper
      ctx.globalCompositeOperation = "multiply";
      ctx.drawImage(im, (canvas.width - w) / 2, (canvas.height - h) / 2, w, h);
      ctx.globalCompositeOperation = "source-over";
    }
    ctx.strokeStyle = "#000000";
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    for (const s of this.strokes) {
      const pts = s.points;
      if (!s.pen) {
        ctx.lineWidth = s.width;
        ctx.beginPath();
        ctx.moveTo(pts[0][0], pts[0][1]);
        for (let i = 1; i < pts.length; i++) ctx.lineTo(pts[i][0], pts[i][1]);
        ctx.stroke();
      } else {
        for (let i = 1; i < pts.length; i++) {
          ctx.lineWidth = s.width * (0.4 + 1.2 * pts[i][2]);
          ctx.beginPath();
          ctx.moveTo(pts[i - 1][0], pts[i - 1][1]);
          ctx.lineTo(pts[i][0], pts[i][1]);
          ctx.stroke();
        }
      }
    }
    ctx.restore();
  }

  /** What "Infer" sends: the uploaded file untouched, else the canvas as PNG. */
  sketchBlob() {
    if (this.upload && !this.upload.baked && this.strokes.length === 0) return Promise.resolve(this.upload.file);
    // the drawing alone, without the mannequin, on a canvas of the same size
    const out = document.createElement("canvas");
    out.width = this.canvas.width;
    out.height = this.canvas.height;
    this.paint(out.getContext("2d"), false);
    return new Promise((resolve, reject) =>
      out.toBlob((b) => (b ? resolve(new File([b], "sketch.png", { type: "image/png" })) : reject(new Error("The canvas could not be encoded as PNG."))), "image/png"),
    );
  }
}

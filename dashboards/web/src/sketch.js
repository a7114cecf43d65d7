// The sketch panel: a white canvas drawn with pointer events (mouse, pen, touch),
// undo and clear, or an uploaded PNG/JPEG. `sketchBlob()` gives what "Infer" sends.

const STROKE_CSS_PX = 3;

export class SketchPad {
  /** canvas: the #sketch-canvas element; onChange(): called after each stroke / clear / undo / upload. */
  constructor(canvas, onChange) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.strokes = []; // [{points: [[x, y, pressure]], width}]
    this.current = null;
    this.upload = null; // {file, image|null}: the uploaded file, sent as is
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

  redraw() {
    const { ctx, canvas } = this;
    ctx.save();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (this.upload?.image) {
      const im = this.upload.image;
      const k = Math.min(canvas.width / im.width, canvas.height / im.height);
      const w = im.width * k;
      const h = im.height * k;
      ctx.drawImage(im, (canvas.width - w) / 2, (canvas.height - h) / 2, w, h);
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
    return new Promise((resolve, reject) =>
      this.canvas.toBlob((b) => (b ? resolve(new File([b], "sketch.png", { type: "image/png" })) : reject(new Error("The canvas could not be encoded as PNG."))), "image/png"),
    );
  }
}

// The 3D view: bodies in neutral grey, garments coloured and textured through their
// UVs. Meshes are z-up metres, so the camera's up is +z; the body faces -y, so the
// camera starts in front of it (at -y). Renders on demand (orbit, zoom, new meshes).

import {
  AmbientLight,
  Box3,
  BufferAttribute,
  BufferGeometry,
  Color,
  DirectionalLight,
  DoubleSide,
  GridHelper,
  Group,
  HemisphereLight,
  Mesh,
  MeshStandardMaterial,
  PerspectiveCamera,
  Scene,
  SRGBColorSpace,
  Vector3,
  WebGLRenderer,
} from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const BODY_GREY = 0x9c9c9c;

function geometryOf(mesh) {
  const g = new BufferGeometry();
  g.setAttribute("position", new BufferAttribute(mesh.vertices.slice(), 3));
  g.setIndex(new BufferAttribute(mesh.faces.slice(), 1));
  if (mesh.uv) g.setAttribute("uv", new BufferAttribute(mesh.uv.slice(), 2));
  g.computeVertexNormals();
  g.computeBoundingSphere();
  return g;
}

/** Update g in place when the topology is the same (cheap while dragging), else rebuild. */
function updateGeometry(obj, mesh) {
  const g = obj.geometry;
  const pos = g.getAttribute("position");
  const idx = g.getIndex();
  const sameTopo =
    pos && idx && pos.array.length === mesh.vertices.length && idx.array.length === mesh.faces.length &&
    !!g.getAttribute("uv") === !!mesh.uv;
  if (!sameTopo) {
    g.dispose();
    obj.geometry = geometryOf(mesh);
    return;
  }
  pos.array.set(mesh.vertices);
  pos.needsUpdate = true;
  let changedFaces = false;
  for (let i = 0; i < mesh.faces.length; i++) {
    if (idx.array[i] !== mesh.faces[i]) {
      changedFaces = true;
      break;
    }
  }
  if (changedFaces) {
    idx.array.set(mesh.faces);
    idx.needsUpdate = true;
  }
  if (mesh.uv) {
    const uv = g.getAttribute("uv");
    uv.array.set(mesh.uv);
    uv.needsUpdate = true;
  }
  g.computeVertexNormals();
  g.computeBoundingSphere();
}

export class Stage {
  /** container: an element the canvas fills; opts.spacing: metres between figures along x. */
  constructor(container, { spacing = 0.9, grid = true } = {}) {
    this.container = container;
    this.spacing = spacing;
    this.figures = []; // [{group, body: Mesh|null, garment: Mesh|null}]
    this.garmentMaterial = new MeshStandardMaterial({ color: 0x3b6fb6, roughness: 0.85, metalness: 0, side: DoubleSide });
    this.bodyMaterial = new MeshStandardMaterial({ color: BODY_GREY, roughness: 0.7, metalness: 0 });
    this.framed = false;
    this.ok = false;
    try {
      this.renderer = new WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    } catch (err) {
      container.classList.add("no-webgl");
      container.textContent = "This browser cannot show the 3D view (WebGL is unavailable); sliders, pattern and exports still work.";
      return;
    }
    this.ok = true;
    this.renderer.outputColorSpace = SRGBColorSpace;
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    container.appendChild(this.renderer.domElement);

    this.scene = new Scene();
    this.scene.background = new Color(0xf4f3f0);
    const hemi = new HemisphereLight(0xffffff, 0x8d8778, 1.4);
    hemi.position.set(0, 0, 1);
    this.scene.add(hemi);
    this.scene.add(new AmbientLight(0xffffff, 0.25));
    const key = new DirectionalLight(0xffffff, 1.6);
    key.position.set(1.2, -2.5, 3);
    this.scene.add(key);
    const rim = new DirectionalLight(0xffffff, 0.6);
    rim.position.set(-1.5, 2, 1.5);
    this.scene.add(rim);
    if (grid) {
      const g = new GridHelper(6, 30, 0xcac6bd, 0xdedad2);
      g.rotation.x = Math.PI / 2; // the grid lies in the floor plane z = 0
      this.scene.add(g);
    }

    this.camera = new PerspectiveCamera(35, 1, 0.05, 50);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(0, -3.2, 1.1);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0, 0.9);
    this.controls.minDistance = 0.4;
    this.controls.maxDistance = 12;
    this.controls.addEventListener("change", () => this.requestRender());
    this.controls.update();

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    if (!this.ok) return;
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, true);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  requestRender() {
    if (!this.ok || this._queued) return;
    this._queued = true;
    requestAnimationFrame(() => {
      this._queued = false;
      this.renderer.render(this.scene, this.camera);
    });
  }

  /** Keep exactly n figures, placed side by side along x and centred. */
  setCount(n) {
    if (!this.ok) return;
    while (this.figures.length > n) {
      const f = this.figures.pop();
      this.scene.remove(f.group);
      f.body?.geometry.dispose();
      f.garment?.geometry.dispose();
    }
    while (this.figures.length < n) {
      const group = new Group();
      this.scene.add(group);
      this.figures.push({ group, body: null, garment: null });
    }
    this.figures.forEach((f, i) => f.group.position.set((i - (n - 1) / 2) * this.spacing, 0, 0));
    this.framed = false;
  }

  _set(i, key, mesh, material) {
    if (!this.ok) return;
    if (this.figures.length <= i) this.setCount(i + 1);
    const f = this.figures[i];
    if (!mesh) {
      if (f[key]) f[key].visible = false;
    } else if (!f[key]) {
      f[key] = new Mesh(geometryOf(mesh), material);
      f.group.add(f[key]);
    } else {
      updateGeometry(f[key], mesh);
      f[key].visible = true;
    }
    if (!this.framed && key === "body" && mesh) this.frame();
    this.requestRender();
  }

  setBody(i, mesh) {
    this._set(i, "body", mesh, this.bodyMaterial);
  }

  setGarment(i, mesh) {
    this._set(i, "garment", mesh, this.garmentMaterial);
  }

  showBodies(visible) {
    this.figures.forEach((f) => f.body && (f.body.visible = visible));
    this.requestRender();
  }

  setFabric(texture, color) {
    if (!this.ok) return;
    this.garmentMaterial.map = texture;
    this.garmentMaterial.color.set(color);
    this.garmentMaterial.needsUpdate = true;
    this.requestRender();
  }

  /** Point the camera at everything shown, from the front. */
  frame() {
    if (!this.ok) return;
    this.scene.updateMatrixWorld(true);
    const box = new Box3();
    this.figures.forEach((f) => f.body && box.expandByObject(f.body));
    this.figures.forEach((f) => f.garment && f.garment.visible && box.expandByObject(f.garment));
    this.frameBox(box);
  }

  /** Point the camera, from the front, at a Box3 (world metres), e.g. all the meshes a view will show. */
  frameBox(box) {
    if (!this.ok || box.isEmpty()) return;
    const c = box.getCenter(new Vector3());
    const size = box.getSize(new Vector3());
    const fov = (this.camera.fov * Math.PI) / 180;
    const fitH = size.z / 2 / Math.tan(fov / 2);
    const fitW = size.x / 2 / Math.tan(fov / 2) / this.camera.aspect;
    const d = 1.15 * Math.max(fitH, fitW, 1) + size.y / 2;
    this.controls.target.copy(c);
    this.camera.position.set(c.x + 0.12 * d, c.y - d, c.z + 0.08 * d);
    this.controls.update();
    this.framed = true;
    this.requestRender();
  }
}

// Procedural fabric textures drawn on a canvas: grey-scale tiles multiplied by the
// garment colour in the material, applied through the mesh UVs (metres in the
// pattern layout), so one tile spans `tileCm` centimetres of fabric.

import { CanvasTexture, RepeatWrapping, SRGBColorSpace } from "three";

export const TEXTURES = ["stripes", "checks", "dots", "plain"];

const SIZE = 128;

function draw(name) {
  const c = document.createElement("canvas");
  c.width = SIZE;
  c.height = SIZE;
  const g = c.getContext("2d");
  g.fillStyle = "#ffffff";
  g.fillRect(0, 0, SIZE, SIZE);
  g.fillStyle = "#8a8a8a";
  if (name === "stripes") {
    g.fillRect(0, 0, SIZE, SIZE * 0.35);
    g.fillStyle = "#c8c8c8";
    g.fillRect(0, SIZE * 0.62, SIZE, SIZE * 0.08);
  } else if (name === "checks") {
    g.fillRect(0, 0, SIZE / 2, SIZE / 2);
    g.fillRect(SIZE / 2, SIZE / 2, SIZE / 2, SIZE / 2);
    g.fillStyle = "#b5b5b5";
    g.fillRect(SIZE / 2, 0, SIZE / 2, SIZE / 2);
    g.fillRect(0, SIZE / 2, SIZE / 2, SIZE / 2);
  } else if (name === "dots") {
    for (const [x, y] of [[0.25, 0.25], [0.75, 0.75]]) {
      g.beginPath();
      g.arc(x * SIZE, y * SIZE, SIZE * 0.13, 0, 2 * Math.PI);
      g.fill();
    }
  }
  return c;
}

const cache = new Map();

/** A repeating texture (null for "plain"), one tile per `tileCm` cm of UV (metres). */
export function fabricTexture(name, tileCm) {
  if (name === "plain" || !TEXTURES.includes(name)) return null;
  let tex = cache.get(name);
  if (!tex) {
    tex = new CanvasTexture(draw(name));
    tex.wrapS = RepeatWrapping;
    tex.wrapT = RepeatWrapping;
    tex.colorSpace = SRGBColorSpace;
    tex.anisotropy = 4;
    cache.set(name, tex);
  }
  const repeat = 100 / Math.max(0.5, tileCm);
  tex.repeat.set(repeat, repeat);
  return tex;
}

/** A small swatch (data URL) for the texture picker. */
export function swatch(name, color) {
  const c = document.createElement("canvas");
  c.width = 32;
  c.height = 32;
  const g = c.getContext("2d");
  g.fillStyle = color;
  g.fillRect(0, 0, 32, 32);
  if (name !== "plain") {
    g.globalCompositeOperation = "multiply";
    const tile = draw(name);
    g.drawImage(tile, 0, 0, 16, 16);
    g.drawImage(tile, 16, 0, 16, 16);
    g.drawImage(tile, 0, 16, 16, 16);
    g.drawImage(tile, 16, 16, 16, 16);
  }
  return c.toDataURL();
}

// How one buffer is drawn by its kind: images tone mapped (radiance) or mapped linearly (normals,
// depth, positions, depth-map atlases, pyramids); points, lines and polygons as a 2D plot; any
// other table as a count of rows. Each view says in `data-ready` whether it drew something.
import { sequential } from "../render/colormap";
import { channelRange, normalized, tonemap } from "../render/tonemap";
import type { BufferData, ImageBufferData, TableBufferData } from "../types";
import { el, formatNumber } from "../util/dom";
import { ImageView } from "../ui/imageView";
import { type PlotContent, Plot2D } from "../ui/plot2d";
import { GROUP, STATE, X, Y, maxOf, pick, segmentColumns, weights } from "./tableColumns";

/** Buffers of radiance: shown like the image, at the shared exposure. (rsm_flux, a texel's watts, is
 * some 1e-5 of the image's radiance: it is mapped from its own range like the other RSM layers.) */
const RADIANCE = new Set(["color", "direct", "indirect", "missing_energy", "error"]);

/** Depth-like values at or beyond this are "nothing there" (cleared depth maps). */
const FAR = 1e29;

export const STATE_COLORS = ["#6fa8ff", "#7be38b", "#ff6b6b", "#ffd166", "#c792ea"];

function imageOf(buffer: ImageBufferData, exposure: number): ImageData {
  if (RADIANCE.has(buffer.name)) return tonemap(buffer, exposure);
  if (buffer.name === "albedo") return tonemap(buffer, 0);
  if (buffer.name === "normal" || buffer.name === "rsm_normal") {
    return normalized(buffer, [-1, -1, -1], [1, 1, 1]);
  }
  const { low, high } = channelRange(buffer, (v) => Math.abs(v) >= FAR);
  if (buffer.channels >= 3 && buffer.name !== "rsm_position") {
    // several channels of one quantity: one range for all
    const lo = Math.min(...low);
    const hi = Math.max(...high);
    return normalized(buffer, low.map(() => lo), high.map(() => hi));
  }
  return normalized(buffer, low, high);
}

export function tablePlot(table: TableBufferData): PlotContent | null {
  const content: PlotContent = { yUp: true };
  const segments = segmentColumns(table);
  if (segments) {
    const [x0, y0, x1, y1] = segments;
    content.segments = Array.from(x0, (_, i) => ({ x0: x0[i], y0: y0[i], x1: x1[i], y1: y1[i], color: "#8fb8ff" }));
    return content;
  }
  const x = pick(table, X);
  const y = pick(table, Y);
  if (!x || !y) return null;
  const group = pick(table, GROUP);
  const w = weights(table);
  const wMax = w ? maxOf(w) || 1 : 1;
  if (table.kind === "polygons" && group) {
    const cells = new Map<number, [number, number][]>();
    const cellWeight = new Map<number, number>();
    for (let i = 0; i < table.rows; i++) {
      const id = group[i];
      if (!cells.has(id)) cells.set(id, []);
      cells.get(id)?.push([x[i], y[i]]);
      if (w) cellWeight.set(id, w[i]);
    }
    content.polygons = [...cells.entries()].map(([id, points]) => {
      const [r, g, b] = sequential(Math.sqrt((cellWeight.get(id) ?? 0) / wMax));
      return { points, fill: `rgba(${r | 0},${g | 0},${b | 0},0.55)`, stroke: "rgba(255,255,255,0.6)" };
    });
    return content;
  }
  const state = pick(table, STATE);
  content.points = Array.from(x, (_, i) => ({
    x: x[i],
    y: y[i],
    radius: w ? 1.5 + 4 * Math.sqrt(Math.max(0, w[i]) / wMax) : 2.5,
    color: STATE_COLORS[Math.abs(Math.round(state ? state[i] : 0)) % STATE_COLORS.length],
  }));
  return content;
}

export class BufferView {
  readonly element: HTMLElement;
  private readonly body: HTMLElement;
  private readonly caption: HTMLElement;
  private image: ImageView | null = null;
  private plot: Plot2D | null = null;

  constructor(readonly name: string) {
    this.body = el("div", { class: "buffer-body" });
    this.caption = el("div", { class: "buffer-caption" });
    this.element = el("div", { class: "buffer-view", "data-buffer": name }, this.body, this.caption);
  }

  show(buffer: BufferData | undefined, exposure: number, absent: string | null): boolean {
    if (buffer === undefined) {
      this.clear(absent ?? "waiting…");
      return false;
    }
    const help = typeof buffer.meta.help === "string" ? buffer.meta.help : "";
    this.element.title = help;
    if (buffer.type === "image") {
      if (this.image === null) {
        this.clear("");
        this.image = new ImageView();
        this.body.replaceChildren(this.image.element);
      }
      this.image.show(imageOf(buffer, exposure));
      this.caption.textContent = `${buffer.name} · ${buffer.width}×${buffer.height}×${buffer.channels}`;
      this.element.dataset.ready = "true";
      return true;
    }
    const content = tablePlot(buffer);
    if (content === null) {
      this.clear("");
      this.body.replaceChildren(el("div", { class: "panel-notice info" }, `${buffer.rows} rows: ${Object.keys(buffer.columns).join(", ")}`));
      this.caption.textContent = buffer.name;
      this.element.dataset.ready = String(buffer.rows > 0);
      return buffer.rows > 0;
    }
    if (this.plot === null) {
      this.clear("");
      this.plot = new Plot2D();
      this.body.replaceChildren(this.plot.canvas);
    }
    this.plot.set(content);
    this.caption.textContent = `${buffer.name} · ${formatNumber(buffer.rows)} ${buffer.kind}`;
    this.element.dataset.ready = String(buffer.rows > 0);
    return buffer.rows > 0;
  }

  clear(text: string): void {
    this.image?.dispose();
    this.plot?.dispose();
    this.image = null;
    this.plot = null;
    this.body.replaceChildren(el("div", { class: "panel-notice info" }, text));
    this.caption.textContent = this.name;
    this.element.dataset.ready = "false";
  }

  dispose(): void {
    this.image?.dispose();
    this.plot?.dispose();
  }
}

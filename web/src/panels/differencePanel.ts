// `difference`: the frame minus the step's `compare`, in false colour (red: A brighter, blue: A
// darker, white: equal), as luminance or relative to B; the range is automatic (the 99th percentile)
// and can be made finer or coarser. The relMSE of A against B is printed under it.
import type { Source } from "../render/source";
import { cssGradient, diverging } from "../render/colormap";
import { absQuantile, luminance, relMse, sameSize, signedDifference } from "../render/metrics";
import type { ImageData32 } from "../types";
import { el, formatNumber } from "../util/dom";
import { ImageView } from "../ui/imageView";
import { PanelBase, type PanelContext } from "./panel";
import { sourceNote } from "./sourceImage";

function relativeTo(difference: Float32Array, reference: ImageData32): Float32Array {
  const out = new Float32Array(difference.length);
  const { data, channels } = reference;
  for (let i = 0; i < out.length; i++) {
    const j = i * channels;
    const lum = luminance(data[j], data[j + Math.min(1, channels - 1)], data[j + Math.min(2, channels - 1)]);
    out[i] = difference[i] / (Math.abs(lum) + 0.01);
  }
  return out;
}

export class DifferencePanel extends PanelBase {
  private readonly view = new ImageView();
  private readonly note = el("div", { class: "image-note" });
  private readonly low = el("span", { class: "legend-value" });
  private readonly high = el("span", { class: "legend-value" });
  private readonly summary = el("span", { class: "legend-summary" });
  private readonly mode = el(
    "select",
    { class: "difference-mode", title: "difference of luminance, or relative to B" },
    el("option", { value: "absolute" }, "A − B"),
    el("option", { value: "relative" }, "(A − B) / B"),
  );
  /** the range is the automatic one times 2^zoom */
  private zoom = 0;

  constructor(ctx: PanelContext) {
    super(ctx, "difference-panel");
    const finer = el("button", { class: "small", title: "a finer range: smaller differences show" }, "−");
    const coarser = el("button", { class: "small", title: "a coarser range" }, "+");
    finer.addEventListener("click", () => this.setZoom(this.zoom - 1));
    coarser.addEventListener("click", () => this.setZoom(this.zoom + 1));
    this.mode.addEventListener("change", () => this.schedule());
    const bar = el("span", { class: "legend-bar" });
    bar.style.background = cssGradient("diverging");
    const legend = el("div", { class: "legend" }, this.low, bar, this.high, finer, coarser, this.mode, this.summary);
    this.element.append(this.view.element, this.note, legend);
  }

  private setZoom(zoom: number): void {
    this.zoom = Math.max(-8, Math.min(8, zoom));
    this.element.dataset.zoom = String(this.zoom);
    this.schedule();
  }

  protected sources(): Source[] {
    const compare = this.ctx.renders.compare?.source;
    return compare ? [this.ctx.renders.main, compare] : [this.ctx.renders.main];
  }

  protected draw(): void {
    const a = this.ctx.renders.main;
    const b = this.ctx.renders.compare?.source ?? null;
    const colorA = a.frame?.color ?? null;
    const colorB = b?.frame?.color ?? null;
    const note = sourceNote(a) ?? (b ? sourceNote(b) : null);
    this.note.textContent = colorA && colorB ? "" : (note?.text ?? "waiting for both images…");
    this.note.className = `image-note ${note?.kind ?? "wait"}`;
    if (colorA === null || colorB === null || !sameSize(colorA, colorB)) {
      this.setReady(false, this.note.textContent ?? "");
      return;
    }
    let difference = signedDifference(colorA, colorB);
    if (this.mode.value === "relative") difference = relativeTo(difference, colorB);
    const range = (absQuantile(difference, 0.99) || 1e-6) * Math.pow(2, this.zoom);
    const image = new ImageData(colorA.width, colorA.height);
    for (let i = 0; i < difference.length; i++) {
      const [r, g, bl] = diverging(difference[i] / range);
      image.data[i * 4] = r;
      image.data[i * 4 + 1] = g;
      image.data[i * 4 + 2] = bl;
      image.data[i * 4 + 3] = 255;
    }
    this.view.show(image);
    this.low.textContent = `−${formatNumber(range, 2)}`;
    this.high.textContent = `+${formatNumber(range, 2)}`;
    this.summary.textContent = `B: ${this.ctx.renders.compare?.label ?? ""} · relMSE ${formatNumber(relMse(colorA, colorB), 3)}`;
    this.setReady(true);
  }

  resize(): void {
    this.schedule();
  }

  dispose(): void {
    this.view.dispose();
    super.dispose();
  }
}

// `error`: the per-pixel error, (x − r)² / (r² + 0.01) (the relMSE's summand), in false colour on a
// square-root scale: the frame's `error` buffer where the method gives one, else computed here
// against the step's `compare` (the reference unless the step names another).
import type { Source } from "../render/source";
import { cssGradient, sequential } from "../render/colormap";
import { absQuantile, relMse, relativeErrorMap, sameSize } from "../render/metrics";
import { el, formatNumber } from "../util/dom";
import { ImageView } from "../ui/imageView";
import { PanelBase, type PanelContext } from "./panel";
import { sourceNote } from "./sourceImage";

export class ErrorPanel extends PanelBase {
  private readonly view = new ImageView();
  private readonly note = el("div", { class: "image-note" });
  private readonly high = el("span", { class: "legend-value" });
  private readonly summary = el("span", { class: "legend-summary" });

  constructor(ctx: PanelContext) {
    super(ctx, "error-panel");
    const bar = el("span", { class: "legend-bar" });
    bar.style.background = cssGradient("sequential");
    this.element.append(
      this.view.element,
      this.note,
      el("div", { class: "legend" }, el("span", { class: "legend-value" }, "0"), bar, this.high, this.summary),
    );
  }

  protected sources(): Source[] {
    const compare = this.ctx.renders.compare?.source;
    return compare ? [this.ctx.renders.main, compare] : [this.ctx.renders.main];
  }

  protected draw(): void {
    const a = this.ctx.renders.main;
    const frame = a.frame;
    const b = this.ctx.renders.compare?.source ?? null;
    const own = frame?.buffers.get("error");
    let values: Float32Array | null = null;
    let width = 0;
    let height = 0;
    let label = "";
    if (own && own.type === "image") {
      values = own.channels === 1 ? own.data : Float32Array.from({ length: own.width * own.height }, (_, i) => own.data[i * own.channels]);
      ({ width, height } = own);
      label = "the method's error buffer";
    } else if (frame?.color && b?.frame?.color && sameSize(frame.color, b.frame.color)) {
      values = relativeErrorMap(frame.color, b.frame.color);
      ({ width, height } = frame.color);
      label = `against ${this.ctx.renders.compare?.label} · relMSE ${formatNumber(relMse(frame.color, b.frame.color), 3)}`;
    }
    const note = sourceNote(a) ?? (b ? sourceNote(b) : null);
    this.note.textContent = values ? "" : (note?.text ?? "waiting for the reference…");
    this.note.className = `image-note ${note?.kind ?? "wait"}`;
    if (values === null) {
      this.setReady(false, this.note.textContent ?? "");
      return;
    }
    const top = absQuantile(values, 0.99) || 1e-9;
    const image = new ImageData(width, height);
    for (let i = 0; i < values.length; i++) {
      const [r, g, bl] = sequential(Math.sqrt(Math.max(0, values[i]) / top));
      image.data.set([r, g, bl, 255], i * 4);
    }
    this.view.show(image);
    this.high.textContent = formatNumber(top, 2);
    this.summary.textContent = label;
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

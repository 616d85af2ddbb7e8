// `reference-wipe`: the frame (A, left of the line) against the step's `compare` (B, right of it);
// drag the line across the image.
import type { Source } from "../render/source";
import { tonemap } from "../render/tonemap";
import { el } from "../util/dom";
import { ImageView } from "../ui/imageView";
import { PanelBase, type PanelContext } from "./panel";
import { sourceNote } from "./sourceImage";

export class WipePanel extends PanelBase {
  private readonly view = new ImageView();
  private readonly line = el("div", { class: "wipe-line" }, el("div", { class: "wipe-handle" }));
  private readonly labelA = el("div", { class: "image-label left" });
  private readonly labelB = el("div", { class: "image-label right" });
  private readonly note = el("div", { class: "image-note" });
  private position = 0.5;

  constructor(ctx: PanelContext) {
    super(ctx, "wipe-panel");
    this.view.overlay.append(this.line, this.labelA, this.labelB);
    this.element.append(this.view.element, this.note);
    this.element.dataset.wipe = String(this.position);
    let dragging = false;
    const move = (event: PointerEvent): void => {
      this.position = this.view.fractionAt(event);
      this.element.dataset.wipe = this.position.toFixed(3);
      this.schedule();
    };
    this.view.frame.addEventListener("pointerdown", (event) => {
      dragging = true;
      this.view.frame.setPointerCapture(event.pointerId);
      move(event);
    });
    this.view.frame.addEventListener("pointermove", (event) => dragging && move(event));
    this.view.frame.addEventListener("pointerup", () => (dragging = false));
  }

  protected sources(): Source[] {
    const compare = this.ctx.renders.compare?.source;
    return compare ? [this.ctx.renders.main, compare] : [this.ctx.renders.main];
  }

  protected draw(): void {
    const a = this.ctx.renders.main;
    const shown = this.ctx.renders.compare;
    const b = shown?.source ?? null;
    const exposure = this.ctx.exposure.value;
    this.labelA.textContent = `A: ${this.ctx.step.method}`;
    this.labelB.textContent = `B: ${shown?.label ?? "—"}`;
    this.line.style.left = `${this.position * 100}%`;
    const colorA = a.frame?.color ?? null;
    const colorB = b?.frame?.color ?? null;
    const note = sourceNote(a) ?? (b ? sourceNote(b) : null);
    this.note.textContent = note ? (b && note === sourceNote(b) ? `B: ${note.text}` : note.text) : "";
    this.note.className = `image-note ${note?.kind ?? ""}`;
    if (colorA === null) {
      this.setReady(false, note?.text ?? "");
      return;
    }
    const imageA = tonemap(colorA, exposure);
    if (colorB !== null && colorB.width === colorA.width && colorB.height === colorA.height) {
      const imageB = tonemap(colorB, exposure);
      const split = Math.round(this.position * colorA.width);
      for (let y = 0; y < colorA.height; y++) {
        const row = y * colorA.width * 4;
        imageA.data.set(imageB.data.subarray(row + split * 4, row + colorA.width * 4), row + split * 4);
      }
    }
    this.view.show(imageA);
    this.setReady(true, colorB === null ? "B is not there yet" : "");
  }

  resize(): void {
    this.schedule();
  }

  dispose(): void {
    this.view.dispose();
    super.dispose();
  }
}

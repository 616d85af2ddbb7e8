// An image drawn at its own resolution and shown as large as its box allows, aspect kept; with an
// overlay of the same size for labels, markers and the wipe line, and pointer-to-pixel mapping.
import { el } from "../util/dom";

export class ImageView {
  readonly element: HTMLDivElement;
  readonly frame: HTMLDivElement;
  readonly canvas: HTMLCanvasElement;
  readonly overlay: HTMLDivElement;
  private readonly context: CanvasRenderingContext2D;
  private readonly observer: ResizeObserver;

  constructor(className = "") {
    this.canvas = el("canvas", { class: "image-canvas", width: 1, height: 1 });
    this.overlay = el("div", { class: "image-overlay" });
    this.frame = el("div", { class: "image-frame" }, this.canvas, this.overlay);
    this.element = el("div", { class: `image-view ${className}` }, this.frame);
    const context = this.canvas.getContext("2d", { willReadFrequently: true });
    if (context === null) throw new Error("no 2D canvas");
    this.context = context;
    this.observer = new ResizeObserver(() => this.fit());
    this.observer.observe(this.element);
  }

  get width(): number {
    return this.canvas.width;
  }

  get height(): number {
    return this.canvas.height;
  }

  show(image: ImageData | ImageBitmap): void {
    if (this.canvas.width !== image.width || this.canvas.height !== image.height) {
      this.canvas.width = image.width;
      this.canvas.height = image.height;
      this.fit();
    }
    if (image instanceof ImageData) this.context.putImageData(image, 0, 0);
    else this.context.drawImage(image, 0, 0);
  }

  /** The 2D context, for drawing over what `show` put there. */
  get draw(): CanvasRenderingContext2D {
    return this.context;
  }

  /** The image pixel under a pointer event, or null outside the image. */
  pixelAt(event: MouseEvent): [number, number] | null {
    const rect = this.canvas.getBoundingClientRect();
    const x = Math.floor(((event.clientX - rect.left) / rect.width) * this.canvas.width);
    const y = Math.floor(((event.clientY - rect.top) / rect.height) * this.canvas.height);
    if (x < 0 || y < 0 || x >= this.canvas.width || y >= this.canvas.height) return null;
    return [x, y];
  }

  /** Where a pointer event is across the image, 0..1 (clamped). */
  fractionAt(event: MouseEvent): number {
    const rect = this.canvas.getBoundingClientRect();
    return Math.min(1, Math.max(0, (event.clientX - rect.left) / rect.width));
  }

  dispose(): void {
    this.observer.disconnect();
  }

  private fit(): void {
    const box = this.element.getBoundingClientRect();
    if (box.width === 0 || box.height === 0) return;
    const scale = Math.min(box.width / this.canvas.width, box.height / this.canvas.height);
    const width = Math.max(1, Math.floor(this.canvas.width * scale));
    const height = Math.max(1, Math.floor(this.canvas.height * scale));
    this.frame.style.width = `${width}px`;
    this.frame.style.height = `${height}px`;
    this.canvas.classList.toggle("pixelated", scale >= 2);
  }
}

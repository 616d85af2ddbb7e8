// `pdf_conversion`: the change of variables from solid angle to area. A cone of directions dω leaves
// x and covers the patch dA at x′, at distance r, tilted by θ′ from the cone: dA = r² dω / cos θ′,
// so a density per solid angle becomes one per area, p(x′) = p(ω) cos θ′ / r². Drawn in a side view
// with sliders for r, θ′ and the cone; the numbers are the 3D ones.
import katex from "katex";
import { el, formatNumber } from "../util/dom";
import type { Panel, PanelContext } from "./panel";

interface Slider {
  input: HTMLInputElement;
  value: () => number;
}

function slider(label: string, min: number, max: number, step: number, value: number, unit: string): { row: HTMLElement; slider: Slider } {
  const input = el("input", { type: "range", min, max, step, value });
  const output = el("output", {}, `${value}${unit}`);
  input.addEventListener("input", () => (output.textContent = `${input.value}${unit}`));
  return { row: el("label", { class: "widget-slider" }, el("span", {}, label), input, output), slider: { input, value: () => Number(input.value) } };
}

export class PdfConversionPanel implements Panel {
  readonly element: HTMLElement;
  private readonly canvas = el("canvas", { class: "pdf-canvas" });
  private readonly formula = el("div", { class: "pdf-formula" });
  private readonly distance: Slider;
  private readonly tilt: Slider;
  private readonly cone: Slider;
  private readonly observer: ResizeObserver;

  constructor(_ctx: PanelContext) {
    const r = slider("distance r", 0.3, 3, 0.05, 1.2, "");
    const t = slider("tilt θ′", 0, 80, 1, 30, "°");
    const c = slider("cone dω", 0.002, 0.05, 0.001, 0.01, " sr");
    this.distance = r.slider;
    this.tilt = t.slider;
    this.cone = c.slider;
    this.element = el(
      "div",
      { class: "panel-content pdf-panel", "data-ready": "true" },
      el("div", { class: "pdf-drawing" }, this.canvas),
      el("div", { class: "pdf-side" }, r.row, t.row, c.row, this.formula),
    );
    for (const s of [this.distance, this.tilt, this.cone]) s.input.addEventListener("input", () => this.draw());
    this.observer = new ResizeObserver(() => this.draw());
    this.observer.observe(this.canvas);
  }

  private draw(): void {
    const r = this.distance.value();
    const theta = (this.tilt.value() * Math.PI) / 180;
    const dOmega = this.cone.value();
    const pOmega = 1 / (2 * Math.PI); // uniform over the hemisphere
    const dA = (r * r * dOmega) / Math.cos(theta);
    const pArea = (pOmega * Math.cos(theta)) / (r * r);
    this.formula.innerHTML = katex.renderToString(
      `\\begin{aligned} dA &= \\frac{r^2\\,d\\omega}{\\cos\\theta'} = ${formatNumber(dA, 3)} \\\\ ` +
        `p(\\mathbf{x}') &= p(\\omega)\\,\\frac{\\cos\\theta'}{r^2} = \\frac{1}{2\\pi}\\cdot\\frac{${Math.cos(theta).toFixed(3)}}{${(r * r).toFixed(3)}} = ${formatNumber(pArea, 3)} \\end{aligned}`,
      { displayMode: true, throwOnError: false },
    );

    const ratio = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(this.canvas.clientWidth * ratio));
    const h = Math.max(1, Math.round(this.canvas.clientHeight * ratio));
    this.canvas.width = w;
    this.canvas.height = h;
    const g = this.canvas.getContext("2d");
    if (!g) return;
    g.clearRect(0, 0, w, h);
    const unit = Math.min(w / 4, h / 2.2);
    const x = { x: unit * 0.4, y: h / 2 };
    const hit = { x: x.x + r * unit, y: h / 2 };
    // half-angle of the drawn cone: a 2D stand-in for the solid angle (scaled to be visible)
    const half = Math.sqrt(dOmega / Math.PI) * 1.6;
    // the surface at x', tilted: its normal makes θ' with the direction back to x
    const along = { x: Math.sin(theta), y: Math.cos(theta) };
    const ends = [-1, 1].map((s) => {
      const dir = { x: 1, y: Math.tan(half) * s };
      // intersect x + t·dir with the line through hit along `along`
      const det = dir.x * -along.y + along.x * dir.y;
      const t = ((hit.x - x.x) * -along.y + along.x * (hit.y - x.y)) / det;
      return { x: x.x + t * dir.x, y: x.y + t * dir.y };
    });
    g.lineWidth = 1.5 * ratio;
    g.strokeStyle = "#888";
    g.beginPath();
    g.moveTo(hit.x - along.x * unit * 0.9, hit.y - along.y * unit * 0.9);
    g.lineTo(hit.x + along.x * unit * 0.9, hit.y + along.y * unit * 0.9);
    g.stroke();
    g.fillStyle = "rgba(255, 209, 102, 0.25)";
    g.beginPath();
    g.moveTo(x.x, x.y);
    g.lineTo(ends[0].x, ends[0].y);
    g.lineTo(ends[1].x, ends[1].y);
    g.closePath();
    g.fill();
    g.strokeStyle = "#ffd166";
    g.lineWidth = 4 * ratio;
    g.beginPath();
    g.moveTo(ends[0].x, ends[0].y);
    g.lineTo(ends[1].x, ends[1].y);
    g.stroke();
    // the normal at x'
    g.strokeStyle = "#7be38b";
    g.lineWidth = 1.5 * ratio;
    g.beginPath();
    g.moveTo(hit.x, hit.y);
    g.lineTo(hit.x - along.y * unit * 0.5, hit.y + along.x * unit * 0.5);
    g.stroke();
    g.fillStyle = "#eee";
    g.font = `${14 * ratio}px sans-serif`;
    g.fillText("x", x.x - 16 * ratio, x.y + 5 * ratio);
    g.fillText("x′", hit.x + 10 * ratio, hit.y - 10 * ratio);
    g.fillText("dω", x.x + unit * 0.25, x.y - 12 * ratio);
    g.fillText("dA", ends[1].x + 8 * ratio, ends[1].y + 14 * ratio);
    g.fillStyle = "#7be38b";
    g.fillText("n′", hit.x - along.y * unit * 0.5 - 20 * ratio, hit.y + along.x * unit * 0.5);
    g.beginPath();
    g.arc(x.x, x.y, 3 * ratio, 0, 2 * Math.PI);
    g.fillStyle = "#fff";
    g.fill();
  }

  dispose(): void {
    this.observer.disconnect();
  }
}

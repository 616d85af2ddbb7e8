// `error_plot`: relMSE against time, log-log (uPlot): one curve for the step's render and one per
// variant, from their progressive frames measured here against the scene's reference, and with
// `benchmark: true` the benchmark report's curves of the scene (dashed).
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { relMse, sameSize } from "../render/metrics";
import { sceneId } from "../render/references";
import type { Source } from "../render/source";
import type { ImageData32 } from "../types";
import { el } from "../util/dom";
import { type Curve, findReport, loadCurves } from "./benchmarkCurves";
import { PanelBase, type PanelContext } from "./panel";
import { sourceNote } from "./sourceImage";

const COLORS = ["#ffd166", "#6fa8ff", "#7be38b", "#ff6b6b", "#c792ea", "#f78c6c", "#89ddff"];

interface Series {
  label: string;
  time: number[];
  value: number[];
  dashed: boolean;
}

export class ErrorPlotPanel extends PanelBase {
  private readonly box = el("div", { class: "plot-box" });
  private readonly caption = el("div", { class: "buffer-caption" });
  private plot: uPlot | null = null;
  private plotKey = "";
  private benchmark: Curve[] = [];
  private readonly measured = new WeakMap<ImageData32, { reference: ImageData32; value: number }>();
  private readonly observer: ResizeObserver;

  constructor(ctx: PanelContext) {
    super(ctx, "error-plot-panel");
    this.element.append(this.box, this.caption);
    this.observer = new ResizeObserver(() => this.fit());
    this.observer.observe(this.box);
    if (ctx.step.benchmark) {
      const width = Number(ctx.step.params.width ?? 256);
      const report = findReport(ctx.benchmarks, sceneId(ctx.step.scene), width);
      if (report) {
        void loadCurves(report).then((curves) => {
          this.benchmark = curves;
          this.schedule();
        });
      }
    }
  }

  protected sources(): Source[] {
    const r = this.ctx.renders;
    return [r.main, r.reference(), ...r.variants.map((v) => v.source)];
  }

  private curveOf(label: string, source: Source, reference: ImageData32): Series {
    const time: number[] = [];
    const value: number[] = [];
    for (const point of source.history) {
      if (!sameSize(point.color, reference) || !(point.time > 0)) continue;
      let known = this.measured.get(point.color);
      if (!known || known.reference !== reference) {
        known = { reference, value: relMse(point.color, reference) };
        this.measured.set(point.color, known);
      }
      if (known.value > 0) {
        time.push(point.time);
        value.push(known.value);
      }
    }
    return { label, time, value, dashed: false };
  }

  protected draw(): void {
    const renders = this.ctx.renders;
    const reference = renders.reference();
    const refColor = reference.frame?.color ?? null;
    const series: Series[] = [];
    if (refColor) {
      series.push(this.curveOf(`${this.ctx.step.method} (this step)`, renders.main, refColor));
      for (const variant of renders.variants) {
        if (variant.shared) continue; // the reference itself
        series.push(this.curveOf(variant.label, variant.source, refColor));
      }
    }
    for (const curve of this.benchmark) {
      series.push({ label: `benchmark: ${curve.label}`, time: curve.time, value: curve.relmse, dashed: true });
    }
    const points = series.reduce((n, s) => n + s.time.length, 0);
    const refNote = sourceNote(reference);
    this.caption.textContent = refColor
      ? `relMSE against the reference (${reference.stats()?.stored ? "stored" : `pt, ${reference.stats()?.spp ?? "?"} spp`})${reference.state === "done" ? "" : ", which is still rendering"}`
      : `waiting for the reference: ${refNote?.text ?? ""}`;
    this.update(series);
    this.setReady(points > 0, points ? "" : this.caption.textContent);
  }

  private update(series: Series[]): void {
    const times = [...new Set(series.flatMap((s) => s.time))].sort((a, b) => a - b);
    const index = new Map(times.map((t, i) => [t, i]));
    const data: (number | null)[][] = [times];
    for (const s of series) {
      const ys: (number | null)[] = new Array<number | null>(times.length).fill(null);
      s.time.forEach((t, i) => (ys[index.get(t) ?? 0] = s.value[i]));
      data.push(ys);
    }
    const key = series.map((s) => s.label).join("|");
    if (this.plot === null || key !== this.plotKey) {
      this.plot?.destroy();
      this.plotKey = key;
      const { width, height } = this.size();
      this.plot = new uPlot(
        {
          width,
          height,
          scales: { x: { time: false, distr: 3 }, y: { distr: 3 } },
          axes: [
            { label: "time (s)", stroke: "#ccc", grid: { stroke: "#333" }, ticks: { stroke: "#444" } },
            { label: "relMSE", stroke: "#ccc", grid: { stroke: "#333" }, ticks: { stroke: "#444" }, size: 60 },
          ],
          legend: { live: false },
          cursor: { drag: { x: false, y: false } },
          series: [
            { label: "time (s)" },
            ...series.map((s, i) => ({
              label: s.label,
              stroke: COLORS[i % COLORS.length],
              width: 2,
              dash: s.dashed ? [6, 4] : undefined,
              spanGaps: true,
              points: { show: !s.dashed, size: 4 },
            })),
          ],
        },
        data as uPlot.AlignedData,
        this.box,
      );
      this.fit();
    } else {
      this.plot.setData(data as uPlot.AlignedData);
    }
  }

  private size(): { width: number; height: number } {
    const rect = this.box.getBoundingClientRect();
    // uPlot's legend sits under the plot, inside the box (hidden in a small panel)
    const legend = this.box.querySelector<HTMLElement>(".u-legend")?.offsetHeight ?? 0;
    return { width: Math.max(160, Math.floor(rect.width)), height: Math.max(80, Math.floor(rect.height - legend - 4)) };
  }

  private fit(): void {
    if (this.plot === null) return;
    // twice: the legend's height depends on the width
    this.plot.setSize(this.size());
    this.plot.setSize(this.size());
  }

  resize(): void {
    this.fit();
  }

  dispose(): void {
    this.observer.disconnect();
    this.plot?.destroy();
    super.dispose();
  }
}

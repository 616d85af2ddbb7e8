// `disc` (and `disc_points`, `delaunay`, `voronoi` alone): the Nusselt disc of Incremental Instant
// Radiosity: the VPLs as points coloured by state (kept / new / deleted), the Delaunay edges, the
// Voronoi cells shaded by their weight; drawn over the unit disc, in whichever layers the step asks.
import type { TableBufferData } from "../types";
import { el } from "../util/dom";
import { type PlotContent, Plot2D } from "../ui/plot2d";
import { STATE_COLORS, tablePlot } from "./bufferView";
import { PanelBase, type PanelContext } from "./panel";
import { sourceNote } from "./sourceImage";

const STATES = ["kept", "new", "deleted"];

export class DiscPanel extends PanelBase {
  private readonly plot = new Plot2D();
  private readonly caption = el("div", { class: "buffer-caption" });

  constructor(
    ctx: PanelContext,
    private readonly layers: string[],
  ) {
    super(ctx, "disc-panel");
    const legend = el(
      "div",
      { class: "path-legend" },
      ...STATES.map((s, i) => el("span", {}, el("i", { style: `background:${STATE_COLORS[i]}` }), s)),
    );
    this.element.append(el("div", { class: "buffer-body" }, this.plot.canvas));
    if (layers.includes("disc_points")) this.element.append(legend);
    this.element.append(this.caption);
  }

  protected draw(): void {
    const source = this.ctx.renders.main;
    const frame = source.frame;
    const content: PlotContent = { yUp: true, circle: { x: 0, y: 0, r: 1 }, points: [], segments: [], polygons: [] };
    const found: string[] = [];
    // cells under edges under points
    for (const name of ["voronoi", "delaunay", "disc_points"]) {
      if (!this.layers.includes(name)) continue;
      const buffer = frame?.buffers.get(name);
      if (!buffer || buffer.type !== "table") continue;
      const layer = tablePlot(buffer as TableBufferData);
      if (!layer) continue;
      found.push(`${name} (${buffer.rows})`);
      content.polygons?.push(...(layer.polygons ?? []));
      content.segments?.push(...(layer.segments ?? []).map((s) => ({ ...s, color: "rgba(255,255,255,0.7)" })));
      content.points?.push(...(layer.points ?? []));
    }
    this.plot.set(content);
    const missing = this.layers.filter((l) => frame?.missing.includes(l));
    const note = sourceNote(source);
    this.caption.textContent = found.length
      ? found.join(" · ")
      : missing.length
        ? `this render has no ${missing.join(", ")} buffer`
        : (note?.text ?? "waiting…");
    this.setReady(found.length === this.layers.length, found.length ? "" : this.caption.textContent);
  }

  resize(): void {
    this.schedule();
  }

  dispose(): void {
    this.plot.dispose();
    super.dispose();
  }
}

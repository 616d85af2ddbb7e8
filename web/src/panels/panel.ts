// What every panel gets (the step, its renders, the shared exposure, a way to change a parameter)
// and the base that redraws a panel, at most once per animation frame, when a source it shows changed.
import type { Source } from "../render/source";
import type { StepRenders } from "../render/stepRenders";
import type { BenchmarkReport, MethodSchema, ParamValue, Step } from "../types";
import { el } from "../util/dom";
import type { Observable, Signal } from "../util/observable";

export interface PanelContext {
  step: Step;
  schema: MethodSchema;
  renders: StepRenders;
  exposure: Observable<number>;
  /** emitted after the renders were updated (compare and variants may be other sources now) */
  rendersChanged: Signal;
  /** offered as a control in this step: a panel may change it (e.g. path_pixel by a click) */
  canSet(name: string): boolean;
  setParam(name: string, value: ParamValue): void;
  /** the scene's glTF file, for the 3D view */
  sceneUrl: string;
  benchmarks: BenchmarkReport[];
}

export interface Panel {
  readonly element: HTMLElement;
  /** the panel became the large one, or small again */
  resize?(): void;
  dispose(): void;
}

export abstract class PanelBase implements Panel {
  readonly element: HTMLElement;
  private readonly cleanups: (() => void)[] = [];
  private sourceCleanups: (() => void)[] = [];
  private pending = 0;

  constructor(
    protected readonly ctx: PanelContext,
    className: string,
  ) {
    this.element = el("div", { class: `panel-content ${className}` });
    this.cleanups.push(ctx.rendersChanged.subscribe(() => this.watch()));
    this.cleanups.push(ctx.exposure.subscribe(() => this.schedule()));
    queueMicrotask(() => {
      this.watch();
      this.schedule();
    });
  }

  /** The sources whose changes redraw this panel. */
  protected sources(): Source[] {
    return [this.ctx.renders.main];
  }

  protected abstract draw(): void;

  /** Marks the panel as showing its content (the browser tests wait for it), or says why not. */
  protected setReady(ready: boolean, note = ""): void {
    this.element.dataset.ready = String(ready);
    this.element.dataset.note = note;
  }

  protected onDispose(cleanup: () => void): void {
    this.cleanups.push(cleanup);
  }

  schedule(): void {
    if (this.pending) return;
    this.pending = requestAnimationFrame(() => {
      this.pending = 0;
      this.draw();
    });
  }

  dispose(): void {
    cancelAnimationFrame(this.pending);
    for (const cleanup of [...this.cleanups, ...this.sourceCleanups]) cleanup();
  }

  private watch(): void {
    for (const cleanup of this.sourceCleanups) cleanup();
    this.sourceCleanups = this.sources().map((source) => source.changed.subscribe(() => this.schedule()));
    this.schedule();
  }
}

/** A line in a panel that says why it shows nothing (yet). */
export function notice(text: string, kind: "wait" | "info" | "error" = "info"): HTMLElement {
  return el("div", { class: `panel-notice ${kind}` }, text);
}

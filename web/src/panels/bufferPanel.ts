// A panel of one or more of the frame's buffers side by side (`rsm`: flux, normal, position; any
// contract buffer name: that buffer), each drawn by its kind.
import { PanelBase, type PanelContext } from "./panel";
import { BufferView } from "./bufferView";
import { sourceNote } from "./sourceImage";

export class BufferPanel extends PanelBase {
  private readonly views: BufferView[];

  constructor(ctx: PanelContext, names: string[]) {
    super(ctx, `buffer-panel count-${names.length}`);
    this.views = names.map((name) => new BufferView(name));
    this.element.append(...this.views.map((v) => v.element));
  }

  protected draw(): void {
    const source = this.ctx.renders.main;
    const frame = source.frame;
    const note = sourceNote(source);
    let shown = 0;
    for (const view of this.views) {
      const absent = frame?.missing.includes(view.name)
        ? `this render has no ${view.name} buffer`
        : (note?.text ?? null);
      if (view.show(frame?.buffers.get(view.name), this.ctx.exposure.value, absent)) shown++;
    }
    this.setReady(shown === this.views.length, shown ? "" : (note?.text ?? "waiting…"));
  }

  resize(): void {
    this.schedule();
  }

  dispose(): void {
    for (const view of this.views) view.dispose();
    super.dispose();
  }
}

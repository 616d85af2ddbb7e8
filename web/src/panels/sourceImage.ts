// A source's latest colour as something to draw, at the shared exposure (its preview while the full
// frame is on its way); and what to say instead while it has none (waiting, not built yet, failed),
// or (previewNote) that what it shows is a preview.
import type { Source } from "../render/source";
import { tonemap } from "../render/tonemap";

export function sourceImage(source: Source, exposure: number): ImageData | ImageBitmap | null {
  const frame = source.preview ?? source.frame;
  if (frame === null) return null;
  if (frame.color !== null) return tonemap(frame.color, exposure);
  return frame.display;
}

/** The tag of a preview, where a panel shows one (sourceImage). */
export function previewNote(source: Source): { text: string; kind: "preview" } | null {
  const p = source.preview?.stats.preview;
  if (!p) return null;
  // a preview that gathers fewer VPLs than the render (a new shadow-map setting: the maps it could afford)
  const fewer = p.vpls !== undefined && p.full_vpls !== undefined && p.vpls < p.full_vpls ? `, ${p.vpls} of ${p.full_vpls} VPLs` : "";
  return { text: `preview ${p.width}×${p.height}${fewer}`, kind: "preview" };
}

export function sourceNote(source: Source): { text: string; kind: "wait" | "info" | "error" } | null {
  switch (source.state) {
    case "unavailable":
      return { text: `${source.message}: it shows here once the server has it`, kind: "info" };
    case "error":
      return { text: source.message || "the render failed", kind: "error" };
    case "waiting":
      return source.frame === null ? { text: "rendering…", kind: "wait" } : null;
    case "idle":
      return source.frame === null ? { text: "not rendered", kind: "info" } : null;
    default:
      return null;
  }
}

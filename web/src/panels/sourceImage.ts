// A source's latest colour as something to draw, at the shared exposure; and what to say instead
// while it has none (waiting, not built yet, failed).
import type { Source } from "../render/source";
import { tonemap } from "../render/tonemap";

export function sourceImage(source: Source, exposure: number): ImageData | ImageBitmap | null {
  const frame = source.frame;
  if (frame === null) return null;
  if (frame.color !== null) return tonemap(frame.color, exposure);
  return frame.display;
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

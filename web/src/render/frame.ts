// One frame of a render as it came over WS /api/stream: its stats, its colour as linear floats (the
// `color` buffer) or, for a method without one, the display image, and the buffers asked for.
import type { BufferData, FrameStats, ImageData32 } from "../types";
import { decodeHalf } from "../util/half";

export interface Frame {
  index: number;
  final: boolean;
  stats: FrameStats;
  color: ImageData32 | null;
  display: ImageBitmap | null;
  buffers: Map<string, BufferData>;
  /** buffers asked for that this method's frames do not have */
  missing: string[];
  /** every buffer the frame has (told when one asked for is missing) */
  available: string[];
}

export interface MessageHeader {
  type: "frame" | "buffer";
  id?: number | string | null;
  render?: number;
  frame?: number;
  final?: boolean;
  buffer?: string;
  kind?: string;
  encoding?: string;
  dtype?: "float16" | "float32" | "uint8";
  shape?: number[];
  columns?: string[];
  rows?: number;
  meta?: Record<string, unknown>;
  stats?: FrameStats;
  missing_buffers?: string[];
  available_buffers?: string[];
}

/** A binary message: uint32 little-endian header length, the JSON header, the payload (8-aligned). */
export function parseMessage(data: ArrayBuffer): { header: MessageHeader; payloadOffset: number } {
  const length = new DataView(data).getUint32(0, true);
  const text = new TextDecoder().decode(new Uint8Array(data, 4, length));
  return { header: JSON.parse(text) as MessageHeader, payloadOffset: 4 + length };
}

function floats(data: ArrayBuffer, offset: number, count: number, dtype: string | undefined): Float32Array {
  if (dtype === "float16") return decodeHalf(data, offset, count);
  return new Float32Array(data.slice(offset, offset + count * 4));
}

export function decodeBuffer(header: MessageHeader, data: ArrayBuffer, offset: number): BufferData {
  const name = header.buffer ?? "?";
  const kind = header.kind ?? "image";
  const meta = header.meta ?? {};
  if (header.encoding === "table") {
    const rows = header.rows ?? 0;
    const columns: Record<string, Float32Array> = {};
    (header.columns ?? []).forEach((column, i) => {
      columns[column] = floats(data, offset + i * rows * 4, rows, "float32");
    });
    return { type: "table", name, kind, meta, rows, columns };
  }
  const shape = header.shape ?? [0, 0, 1];
  const [height, width] = shape;
  const channels = shape.length > 2 ? shape.slice(2).reduce((a, b) => a * b, 1) : 1;
  const values = floats(data, offset, width * height * channels, header.dtype);
  return { type: "image", name, kind, meta, width, height, channels, data: values };
}

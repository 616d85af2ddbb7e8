// Column conventions of the table buffers (points, lines, polygons): which columns are the 2D
// coordinates, the weight, the state; the first that a buffer has wins. Buffers of methods still
// being built are shown by these names, so a new buffer needs no code here if it follows them.
import type { TableBufferData } from "../types";

export const X = ["u", "x", "px", "s"];
export const Y = ["v", "y", "py", "t"];
export const WEIGHT = ["weight", "w", "area", "power", "intensity"];
export const STATE = ["state", "kind", "status"];
export const GROUP = ["cell", "polygon", "id", "path", "vpl"];

export function pick(table: TableBufferData, names: string[]): Float32Array | null {
  for (const name of names) {
    if (name in table.columns) return table.columns[name];
  }
  return null;
}

export function pickName(table: TableBufferData, names: string[]): string | null {
  return names.find((name) => name in table.columns) ?? null;
}

/** Segment end points: x0, y0, x1, y1 by the coordinate names above with 0/1 appended. */
export function segmentColumns(table: TableBufferData): Float32Array[] | null {
  for (let i = 0; i < X.length; i++) {
    const names = [`${X[i]}0`, `${Y[i]}0`, `${X[i]}1`, `${Y[i]}1`];
    if (names.every((n) => n in table.columns)) return names.map((n) => table.columns[n]);
  }
  return null;
}

/** The power of each row: its weight column, or the luminance of r, g, b. */
export function weights(table: TableBufferData): Float32Array | null {
  const weight = pick(table, WEIGHT);
  if (weight) return weight;
  const { r, g, b } = table.columns;
  if (!r || !g || !b) return null;
  return Float32Array.from(r, (v, i) => 0.2126 * v + 0.7152 * g[i] + 0.0722 * b[i]);
}

export function maxOf(values: Float32Array): number {
  let m = 0;
  for (const v of values) if (Number.isFinite(v) && v > m) m = v;
  return m;
}

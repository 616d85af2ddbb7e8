// Errors against a reference (DESIGN.md, "Accuracy"): relMSE = mean of (x - r)^2 / (r^2 + 0.01) over
// pixels and channels, and the per-pixel maps the difference and error panels show.
import type { ImageData32 } from "../types";

export function sameSize(a: ImageData32, b: ImageData32): boolean {
  return a.width === b.width && a.height === b.height;
}

function rgb(image: ImageData32, pixel: number, channel: number): number {
  const v = image.data[pixel * image.channels + Math.min(channel, image.channels - 1)];
  return Number.isFinite(v) ? v : 0;
}

export function relMse(image: ImageData32, reference: ImageData32): number {
  if (!sameSize(image, reference)) return NaN;
  let sum = 0;
  const n = image.width * image.height;
  for (let i = 0; i < n; i++) {
    for (let c = 0; c < 3; c++) {
      const x = rgb(image, i, c);
      const r = rgb(reference, i, c);
      sum += ((x - r) * (x - r)) / (r * r + 0.01);
    }
  }
  return sum / (n * 3);
}

export function luminance(r: number, g: number, b: number): number {
  return 0.2126 * r + 0.7152 * g + 0.0722 * b;
}

/** Per pixel: the signed difference of luminance, a - b. */
export function signedDifference(a: ImageData32, b: ImageData32): Float32Array {
  const n = a.width * a.height;
  const out = new Float32Array(n);
  for (let i = 0; i < n; i++) {
    out[i] =
      luminance(rgb(a, i, 0), rgb(a, i, 1), rgb(a, i, 2)) - luminance(rgb(b, i, 0), rgb(b, i, 1), rgb(b, i, 2));
  }
  return out;
}

/** Per pixel: the relative squared error averaged over the channels (the relMSE's summand). */
export function relativeErrorMap(image: ImageData32, reference: ImageData32): Float32Array {
  const n = image.width * image.height;
  const out = new Float32Array(n);
  for (let i = 0; i < n; i++) {
    let sum = 0;
    for (let c = 0; c < 3; c++) {
      const x = rgb(image, i, c);
      const r = rgb(reference, i, c);
      sum += ((x - r) * (x - r)) / (r * r + 0.01);
    }
    out[i] = sum / 3;
  }
  return out;
}

/** The q-quantile of |values| (q in [0, 1]), for automatic false-colour ranges. */
export function absQuantile(values: Float32Array, q: number): number {
  const sorted = Float32Array.from(values, Math.abs).sort();
  if (sorted.length === 0) return 0;
  return sorted[Math.min(sorted.length - 1, Math.floor(q * (sorted.length - 1)))];
}

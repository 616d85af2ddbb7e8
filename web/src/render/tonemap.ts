// Linear radiance to 8-bit sRGB with an exposure in stops: the same mapping as the server's PNGs
// (encoding.to_srgb8), so an image looks the same whichever way it came.
import type { ImageData32 } from "../types";

const LUT_SIZE = 4096;
let srgbLut: Uint8ClampedArray | null = null;

function srgb8(x: number): number {
  const y = x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
  return Math.round(y * 255);
}

/** sRGB bytes of values in [0, 1], by a table fine enough that no 8-bit step is skipped. */
function lut(): Uint8ClampedArray {
  if (srgbLut === null) {
    srgbLut = new Uint8ClampedArray(LUT_SIZE + 1);
    for (let i = 0; i <= LUT_SIZE; i++) srgbLut[i] = srgb8(i / LUT_SIZE);
  }
  return srgbLut;
}

export function linearToSrgbByte(x: number): number {
  if (!(x > 0)) return 0;
  if (x >= 1) return 255;
  return lut()[Math.round(x * LUT_SIZE)];
}

/** An RGBA ImageData of an (H, W, C>=1) image: C=1 is grey, C=2 red/green. */
export function tonemap(image: ImageData32, exposure: number, out?: ImageData): ImageData {
  const { width, height, channels, data } = image;
  const target = out && out.width === width && out.height === height ? out : new ImageData(width, height);
  const pixels = target.data;
  const scale = Math.pow(2, exposure) * LUT_SIZE;
  const table = lut();
  const map = (x: number): number => (x > 0 ? (x * scale >= LUT_SIZE ? 255 : table[Math.round(x * scale)]) : 0);
  for (let i = 0, n = width * height; i < n; i++) {
    const s = i * channels;
    const r = map(data[s]);
    const g = channels > 1 ? map(data[s + 1]) : r;
    const b = channels > 2 ? map(data[s + 2]) : channels === 1 ? r : 0;
    pixels[i * 4] = r;
    pixels[i * 4 + 1] = g;
    pixels[i * 4 + 2] = b;
    pixels[i * 4 + 3] = 255;
  }
  return target;
}

/** An ImageData of an image whose values are mapped linearly from [low, high] to [0, 255] (no sRGB):
 *  normals (-1..1), depth, positions, atlases of depth maps. */
export function normalized(image: ImageData32, low: number[], high: number[]): ImageData {
  const { width, height, channels, data } = image;
  const target = new ImageData(width, height);
  const pixels = target.data;
  for (let i = 0, n = width * height; i < n; i++) {
    for (let c = 0; c < 3; c++) {
      const k = channels === 1 ? 0 : c;
      if (k >= channels) {
        pixels[i * 4 + c] = 0;
        continue;
      }
      const v = data[i * channels + k];
      const span = high[k] - low[k];
      pixels[i * 4 + c] = Number.isFinite(v) ? ((v - low[k]) / (span || 1)) * 255 : 0;
    }
    pixels[i * 4 + 3] = 255;
  }
  return target;
}

/** Per-channel finite minimum and maximum, skipping `ignore` (e.g. the far-plane value of depth maps). */
export function channelRange(image: ImageData32, ignore?: (v: number) => boolean): { low: number[]; high: number[] } {
  const low = new Array<number>(image.channels).fill(Infinity);
  const high = new Array<number>(image.channels).fill(-Infinity);
  const { data, channels } = image;
  for (let i = 0; i < data.length; i++) {
    const v = data[i];
    if (!Number.isFinite(v) || (ignore && ignore(v))) continue;
    const c = i % channels;
    if (v < low[c]) low[c] = v;
    if (v > high[c]) high[c] = v;
  }
  for (let c = 0; c < channels; c++) {
    if (!Number.isFinite(low[c])) {
      low[c] = 0;
      high[c] = 1;
    }
  }
  return { low, high };
}

// False colours: a diverging map for signed differences (blue: below, white: equal, red: above) and a
// sequential one for magnitudes (errors, weights). Each is a few stops, interpolated linearly.

type Rgb = [number, number, number];

const DIVERGING: Rgb[] = [
  [5, 48, 97],
  [67, 147, 195],
  [247, 247, 247],
  [214, 96, 77],
  [103, 0, 31],
];

// dark blue, purple, orange, pale yellow (an "inferno"-like ramp)
const SEQUENTIAL: Rgb[] = [
  [0, 0, 4],
  [87, 16, 110],
  [188, 55, 84],
  [249, 142, 9],
  [252, 255, 164],
];

function sample(stops: Rgb[], t: number): Rgb {
  const x = Math.min(1, Math.max(0, t)) * (stops.length - 1);
  const i = Math.min(stops.length - 2, Math.floor(x));
  const f = x - i;
  const a = stops[i];
  const b = stops[i + 1];
  return [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f];
}

/** t in [-1, 1] */
export function diverging(t: number): Rgb {
  return sample(DIVERGING, (t + 1) / 2);
}

/** t in [0, 1] */
export function sequential(t: number): Rgb {
  return sample(SEQUENTIAL, t);
}

/** A CSS gradient of a map, for legends. */
export function cssGradient(map: "diverging" | "sequential"): string {
  const stops = map === "diverging" ? DIVERGING : SEQUENTIAL;
  return `linear-gradient(to right, ${stops.map((c) => `rgb(${c.join(",")})`).join(", ")})`;
}

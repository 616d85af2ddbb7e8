// How a numeric parameter maps onto a slider: linear for short ranges, logarithmic where the range
// spans orders of magnitude (VPLs 1…65536, samples 1…4096, a clamping constant). An integer slider
// steps through distinct values only, so every arrow key press changes the value, and through those its
// schema takes (a shadow map's texels: even, or powers of two). A side that is
// unbounded, or absurdly far from the step's value (max_depth ≤ 100000), is brought near it.
import { bound } from "../render/params";
import type { ParamSpec } from "../types";

export const SLIDER_STEPS = 1000;
/** a range wider than this many times the step's value is cut down to ... */
const FAR = 1000;
/** ... this many times it */
const NEAR = 16;

export interface SliderScale {
  toValue(position: number): number;
  toPosition(value: number): number;
  steps: number;
}

function discrete(values: number[]): SliderScale {
  return {
    steps: values.length - 1,
    toValue: (p) => values[Math.max(0, Math.min(values.length - 1, Math.round(p)))],
    toPosition: (v) => {
      let best = 0;
      values.forEach((x, i) => {
        if (Math.abs(x - v) < Math.abs(values[best] - v)) best = i;
      });
      return best;
    },
  };
}

export function sliderScale(spec: ParamSpec, around: number): SliderScale {
  const integer = spec.type === "integer";
  const low = bound(spec.min) ?? Math.min(0, around);
  const scaleOf = Math.max(Math.abs(around), 1);
  let high = bound(spec.max) ?? Math.max(10, Math.abs(around) * 10, low + 1);
  if (high - low > FAR * scaleOf) high = Math.max(low + NEAR, Math.max(around, low) + NEAR * scaleOf);
  const logLow = low > 0 ? low : integer ? 1 : Math.min(1e-3, Math.abs(around) / 10 || 1e-3);
  const logarithmic = high / logLow > 200;
  const position = (t: number): number =>
    logarithmic ? (t <= 0 ? low : Math.exp(Math.log(logLow) + (Math.log(high) - Math.log(logLow)) * t)) : low + (high - low) * t;
  if (integer) {
    const values = new Set<number>();
    if (spec.values === "powers_of_two") {
      for (let v = 1; v <= high; v *= 2) if (v >= low) values.add(v);
    } else {
      // even: each position's nearest even value inside the range
      const take = spec.values === "even" ? (v: number) => 2 * Math.round(v / 2) : (v: number) => v;
      for (let i = 0; i <= SLIDER_STEPS; i++) {
        const v = take(Math.round(position(i / SLIDER_STEPS)));
        if (v >= low && v <= high) values.add(v);
      }
    }
    return discrete([...values].sort((a, b) => a - b));
  }
  const round = (v: number): number => (v === 0 ? 0 : Number(v.toPrecision(3)));
  return {
    steps: SLIDER_STEPS,
    toValue: (p) => round(position(p / SLIDER_STEPS)),
    toPosition: (v) => {
      if (logarithmic) {
        if (v <= low) return 0;
        const t = (Math.log(Math.max(v, logLow)) - Math.log(logLow)) / (Math.log(high) - Math.log(logLow));
        return Math.max(1, Math.round(t * SLIDER_STEPS));
      }
      return Math.round(((v - low) / (high - low)) * SLIDER_STEPS);
    },
  };
}

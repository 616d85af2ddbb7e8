// The exposure of every image of the page, in stops (keys: + and − change it, 0 resets it).
import { el } from "../util/dom";
import type { Observable } from "../util/observable";

export const EXPOSURE_STEP = 0.5;
const LIMIT = 10;

export function clampExposure(value: number): number {
  return Math.max(-LIMIT, Math.min(LIMIT, value));
}

export function exposureControl(exposure: Observable<number>): { element: HTMLElement; dispose(): void } {
  const input = el("input", { type: "range", min: -LIMIT, max: LIMIT, step: 0.25, name: "exposure", value: exposure.value });
  const output = el("output", { class: "control-value" });
  const show = (v: number): void => {
    input.value = String(v);
    output.textContent = `${v >= 0 ? "+" : "−"}${Math.abs(v).toFixed(2)} EV`;
  };
  show(exposure.value);
  input.addEventListener("input", () => exposure.set(Number(input.value)));
  output.addEventListener("dblclick", () => exposure.set(0));
  const unsubscribe = exposure.subscribe(show);
  const element = el(
    "label",
    { class: "control exposure", title: "exposure of every image (keys + − 0)" },
    el("span", { class: "control-name" }, "exposure"),
    el("span", { class: "control-input" }, input, output),
  );
  return { element, dispose: unsubscribe };
}

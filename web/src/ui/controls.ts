// The step's controls, each made from its parameter's schema (type, range, help), never from the
// lesson: sliders for numbers, switches for booleans, menus for choices, the picked pixel for a
// pixel parameter. Slider moves are sent after a short pause, so a drag does not queue renders.
import type { MethodSchema, ParamSpec, ParamValue, Params } from "../types";
import { el, formatNumber } from "../util/dom";
import { sliderScale } from "./sliderScale";

const DEBOUNCE_MS = 120;

type Change = (name: string, value: ParamValue) => void;

interface Control {
  element: HTMLElement;
  sync(value: ParamValue): void;
}

function numberControl(spec: ParamSpec, value: ParamValue, change: Change): Control {
  const scale = sliderScale(spec, typeof value === "number" ? value : Number(spec.default ?? 0));
  const input = el("input", { type: "range", min: 0, max: scale.steps, step: 1, name: spec.name });
  const output = el("output", { class: "control-value" });
  let timer = 0;
  const show = (v: number): void => {
    output.textContent = formatNumber(v, 3);
  };
  input.addEventListener("input", () => {
    const v = scale.toValue(Number(input.value));
    show(v);
    window.clearTimeout(timer);
    timer = window.setTimeout(() => change(spec.name, v), DEBOUNCE_MS);
  });
  return {
    element: el("span", { class: "control-input" }, input, output),
    sync: (v) => {
      if (typeof v !== "number") return;
      input.value = String(scale.toPosition(v));
      show(v);
    },
  };
}

function booleanControl(spec: ParamSpec, change: Change): Control {
  const input = el("input", { type: "checkbox", name: spec.name });
  input.addEventListener("change", () => change(spec.name, input.checked));
  return {
    element: el("span", { class: "control-input switch" }, input),
    sync: (v) => (input.checked = v === true),
  };
}

function choiceControl(spec: ParamSpec, change: Change): Control {
  const select = el("select", { name: spec.name }, ...(spec.choices ?? []).map((c) => el("option", { value: c }, c)));
  select.addEventListener("change", () => change(spec.name, select.value));
  return {
    element: el("span", { class: "control-input" }, select),
    sync: (v) => (select.value = String(v)),
  };
}

function pixelControl(spec: ParamSpec): Control {
  const output = el("output", { class: "control-value", name: spec.name });
  return {
    element: el("span", { class: "control-input" }, output, el("span", { class: "control-hint" }, "click the image")),
    sync: (v) => (output.textContent = Array.isArray(v) ? `(${v.join(", ")})` : "none"),
  };
}

export class Controls {
  readonly element: HTMLElement;
  private readonly controls = new Map<string, Control>();

  constructor(schema: MethodSchema, names: string[], params: Params, change: Change) {
    this.element = el("div", { class: "controls" });
    for (const name of names) {
      const spec = schema.params.find((p) => p.name === name);
      if (!spec) continue;
      let control: Control | null = null;
      if (spec.type === "integer" || spec.type === "number") control = numberControl(spec, params[name], change);
      else if (spec.type === "boolean") control = booleanControl(spec, change);
      else if (spec.type === "choice") control = choiceControl(spec, change);
      else if (spec.type === "pixel") control = pixelControl(spec);
      if (control === null) continue;
      control.sync(params[name]);
      this.controls.set(name, control);
      this.element.append(
        el("label", { class: "control", title: spec.help ?? "", "data-param": name }, el("span", { class: "control-name" }, name), control.element),
      );
    }
  }

  sync(params: Params): void {
    for (const [name, control] of this.controls) control.sync(params[name]);
  }
}

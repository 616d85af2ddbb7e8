// A render's parameters from the method schema (the one source of names, types, defaults, ranges):
// the schema's defaults, then the step's presets, then what the controls changed; each value held to
// its type and range, and the image fitted into the server's largest resolution keeping its aspect.
import type { MethodSchema, ParamSpec, ParamValue, Params } from "../types";

export function bound(value: number | string | null | undefined): number | null {
  if (typeof value === "number" && Number.isFinite(value)) return value;
  return null;
}

export function clampToSpec(spec: ParamSpec, value: ParamValue): ParamValue {
  switch (spec.type) {
    case "integer":
    case "number": {
      if (typeof value !== "number" || !Number.isFinite(value)) return spec.default;
      let v = spec.type === "integer" ? Math.round(value) : value;
      const low = bound(spec.min);
      const high = bound(spec.max);
      if (low !== null) v = Math.max(low, v);
      if (high !== null) v = Math.min(high, v);
      return v;
    }
    case "boolean":
      return typeof value === "boolean" ? value : spec.default;
    case "choice":
      return typeof value === "string" && spec.choices?.includes(value) ? value : spec.default;
    default:
      return value;
  }
}

/** Names the schema knows, with values held to it; unknown names are dropped. */
export function layer(schema: MethodSchema, base: Params, ...overrides: Params[]): Params {
  const out: Params = { ...base };
  for (const override of overrides) {
    for (const [name, value] of Object.entries(override)) {
      const spec = schema.params.find((p) => p.name === name);
      if (spec) out[name] = clampToSpec(spec, value);
    }
  }
  return out;
}

export function defaults(schema: MethodSchema): Params {
  const out: Params = {};
  for (const spec of schema.params) {
    if (spec.default !== null && spec.default !== undefined) out[spec.name] = spec.default;
  }
  return out;
}

/** The scale (<= 1) that fits width x height into the schema's largest width and height. */
export function fitScale(schema: MethodSchema, width: number, height: number): number {
  const maxW = bound(schema.params.find((p) => p.name === "width")?.max) ?? Infinity;
  const maxH = bound(schema.params.find((p) => p.name === "height")?.max) ?? Infinity;
  return Math.min(1, maxW / width, maxH / height);
}

/** The step's parameters: defaults and presets fitted to the server's resolution limit (pixel
 *  parameters, such as path_pixel, scaled with the image so they stay on the same spot), then what
 *  the controls changed (in the fitted image's pixels). */
export function stepParams(schema: MethodSchema, presets: Params, changes: Params = {}): Params {
  const wanted: Params = { ...defaults(schema), ...presets };
  const width = typeof wanted.width === "number" ? wanted.width : 0;
  const height = typeof wanted.height === "number" ? wanted.height : 0;
  const s = width > 0 && height > 0 ? fitScale(schema, width, height) : 1;
  if (s < 1) {
    wanted.width = Math.max(1, Math.floor(width * s));
    wanted.height = Math.max(1, Math.floor(height * s));
    for (const spec of schema.params) {
      const value = wanted[spec.name];
      if (spec.type === "pixel" && Array.isArray(value) && value.length === 2) {
        wanted[spec.name] = [
          Math.min(wanted.width - 1, Math.floor(value[0] * s)),
          Math.min(wanted.height - 1, Math.floor(value[1] * s)),
        ];
      }
    }
  }
  return layer(schema, {}, wanted, changes);
}

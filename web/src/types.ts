// The shapes of what the server sends (GET /api/methods, /api/lessons/{id}, WS /api/stream), and of
// the lesson steps (lessons/README.md).

export type ParamType = "integer" | "number" | "boolean" | "choice" | "camera" | "pixel";
export type ParamValue = number | boolean | string | number[] | Record<string, unknown> | null;
export type Params = Record<string, ParamValue>;

export interface ParamSpec {
  name: string;
  type: ParamType;
  default: ParamValue;
  /** a number, or "inf"/"-inf"/null for an unbounded side */
  min?: number | string | null;
  max?: number | string | null;
  choices?: string[];
  /** an integer's values of its range, where not all (a shadow map's texels across) */
  values?: "even" | "powers_of_two";
  help?: string;
}

/** a buffer a method declares its frames hold (GET /api/methods) */
export interface BufferSpec {
  name: string;
  kind: string;
  channels?: number;
  columns?: string[];
  help: string;
  /** produced only when every condition holds: "param" (true or set) or "param=value" */
  when?: string[];
}

export interface MethodSchema {
  name: string;
  summary?: string;
  visibility?: string;
  params: ParamSpec[];
  buffers?: BufferSpec[];
}

/** compare / variants: the reference, or another render of the step's scene */
export interface RenderSpecMapping {
  label: string;
  method?: string;
  params?: Params;
  reference?: boolean;
}
export type RenderSpec = "reference" | RenderSpecMapping;

export interface Step {
  id: string;
  title: string;
  scene: string;
  method: string;
  params: Params;
  panels: string[];
  controls: string[];
  compare?: RenderSpec;
  variants?: RenderSpecMapping[];
  benchmark?: boolean;
}

export interface LessonSummary {
  id: string;
  title: string;
  steps: number;
  error?: string;
}

export interface Lesson {
  id: string;
  title: string;
  steps: Step[];
  meta: { summary?: string; lecture?: string[]; references?: string[] };
  body: string;
  error?: string;
}

export interface StageStats {
  status?: string;
  ms?: number;
  [count: string]: unknown;
}

export interface FrameStats {
  method?: string;
  width?: number;
  height?: number;
  frame_index?: number;
  time_s?: number;
  /** set on an interactive render's reduced-resolution first frame: its own size, and (vpls) how many
   * of the full frame's VPLs (full_vpls) it gathered, fewer where it could not afford their maps */
  preview?: { width: number; height: number; divisor: number; vpls?: number; full_vpls?: number };
  spp?: number;
  stages?: Record<string, StageStats>;
  /** the GL methods': the device that rendered them (software: a rasteriser on the CPU, e.g. llvmpipe) */
  gl?: { platform: string; vendor?: string; renderer: string; software?: boolean };
  [key: string]: unknown;
}

/** An (H, W, C) float image, rows top to bottom. */
export interface ImageData32 {
  width: number;
  height: number;
  channels: number;
  data: Float32Array;
}

export interface ImageBufferData extends ImageData32 {
  type: "image";
  name: string;
  kind: string;
  meta: Record<string, unknown>;
}

export interface TableBufferData {
  type: "table";
  name: string;
  kind: string;
  meta: Record<string, unknown>;
  rows: number;
  columns: Record<string, Float32Array>;
}

export type BufferData = ImageBufferData | TableBufferData;

export interface BenchmarkReport {
  scene: string;
  size: number | string;
  url: string;
}

export interface StoredReference {
  scene: string;
  width: number;
  height: number;
  spp: number;
  max_depth: number;
  seed: number;
  url: string;
}

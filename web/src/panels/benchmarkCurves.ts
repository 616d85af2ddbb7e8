// The benchmark report's error-versus-time curves (tests/bench/error_vs_time.py's curves.csv, listed
// by GET /api/benchmarks): one (time, relMSE) curve per label.
import type { BenchmarkReport } from "../types";

export interface Curve {
  label: string;
  time: number[];
  relmse: number[];
}

const cache = new Map<string, Promise<Curve[]>>();

export function parseCurves(csv: string): Curve[] {
  const [head, ...lines] = csv.trim().split(/\r?\n/);
  const names = head.split(",");
  const at = (name: string): number => names.indexOf(name);
  const [label, time, relmse] = [at("label"), at("time_s"), at("relmse")];
  if (label < 0 || time < 0 || relmse < 0) return [];
  const curves = new Map<string, Curve>();
  for (const line of lines) {
    const cells = line.split(",");
    const t = Number(cells[time]);
    const e = Number(cells[relmse]);
    if (!Number.isFinite(t) || !Number.isFinite(e) || t <= 0 || e <= 0) continue;
    const curve = curves.get(cells[label]) ?? { label: cells[label], time: [], relmse: [] };
    curve.time.push(t);
    curve.relmse.push(e);
    curves.set(cells[label], curve);
  }
  return [...curves.values()];
}

/** The report of a scene, at this width if there is one, else at any size. */
export function findReport(reports: BenchmarkReport[], scene: string, width: number): BenchmarkReport | undefined {
  const ofScene = reports.filter((r) => r.scene === scene);
  return ofScene.find((r) => Number(r.size) === width) ?? ofScene[0];
}

export function loadCurves(report: BenchmarkReport): Promise<Curve[]> {
  let curves = cache.get(report.url);
  if (curves === undefined) {
    curves = fetch(report.url)
      .then((r) => (r.ok ? r.text() : ""))
      .then(parseCurves)
      .catch(() => []);
    cache.set(report.url, curves);
  }
  return curves;
}

// How far a progressive render is, from its frame stats and its parameters: the largest of the
// fractions it can tell (samples, VPLs, time budget), since whichever ends first ends the render.
import type { FrameStats, Params } from "../types";

function ratio(done: unknown, total: unknown): number | null {
  if (typeof done !== "number" || typeof total !== "number" || !(total > 0)) return null;
  return Math.min(1, done / total);
}

export function renderProgress(stats: FrameStats | null, params: Params): number | null {
  if (stats === null) return null;
  const parts = [
    ratio(stats.spp, params.spp),
    ratio(stats.vpls_used, stats.vpl_count),
    ratio(stats.time_s, params.time_budget_s),
  ].filter((x): x is number => x !== null);
  return parts.length ? Math.max(...parts) : null;
}

// The REST side of the server: methods, lessons, cached references and benchmark reports.
import type { BenchmarkReport, Lesson, LessonSummary, MethodSchema, StoredReference } from "./types";

export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
}

async function getJson<T>(url: string): Promise<T> {
  const response = await fetch(url, { headers: { Accept: "application/json" } });
  if (!response.ok) {
    let detail = response.statusText;
    try {
      detail = ((await response.json()) as { detail?: string }).detail ?? detail;
    } catch {
      /* not JSON: keep the status text */
    }
    throw new ApiError(response.status, `${url}: ${detail}`);
  }
  return (await response.json()) as T;
}

export const api = {
  methods: () => getJson<MethodSchema[]>("api/methods"),
  lessons: () => getJson<LessonSummary[]>("api/lessons"),
  lesson: (id: string) => getJson<Lesson>(`api/lessons/${encodeURIComponent(id)}`),
  references: () => getJson<StoredReference[]>("api/references"),
  benchmarks: () => getJson<BenchmarkReport[]>("api/benchmarks"),
  limits: async () => (await getJson<{ limits: Record<string, number> }>("api/health")).limits,
};

/** An absolute ws:// URL of a path beside the page (the app may be served under a prefix). */
export function socketUrl(path: string): string {
  const url = new URL(path, window.location.href);
  url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
  return url.toString();
}

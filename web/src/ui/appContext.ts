// What the pages share: the server's methods (polled while a step waits for one), the references,
// the benchmark reports, the page-wide exposure.
import type { ReferenceLibrary } from "../render/references";
import type { BenchmarkReport, LessonSummary, MethodSchema } from "../types";
import type { Observable } from "../util/observable";

export interface AppContext {
  methods: Map<string, MethodSchema>;
  references: ReferenceLibrary;
  benchmarks: BenchmarkReport[];
  lessons: LessonSummary[];
  exposure: Observable<number>;
}

// The first page: every lesson with its summary and number of steps.
import type { Lesson, LessonSummary } from "../types";
import { el } from "../util/dom";

export function lessonList(lessons: LessonSummary[], details: Map<string, Lesson>): HTMLElement {
  const cards = lessons.map((summary, i) => {
    const lesson = details.get(summary.id);
    const first = lesson?.steps[0]?.id;
    return el(
      "a",
      { class: "lesson-card", href: `#/${summary.id}${first ? `/${first}` : ""}`, "data-lesson": summary.id },
      el("span", { class: "lesson-number" }, String(i + 1)),
      el("span", { class: "lesson-card-title" }, summary.title),
      el("span", { class: "lesson-summary" }, summary.error ?? (lesson?.meta.summary as string | undefined) ?? ""),
      el("span", { class: "lesson-steps" }, `${summary.steps} steps`),
    );
  });
  return el(
    "div",
    { class: "lesson-list" },
    el("h1", {}, "Global illumination with many-light methods"),
    el("p", { class: "muted" }, "The lecture step by step, each step beside the live renderer. Keys: ← → steps, 1–9 panels, + − exposure, ? help."),
    el("div", { class: "lesson-grid" }, ...cards),
  );
}

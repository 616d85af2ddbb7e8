// One page per lesson step: the lecture's text on one side, the live view on the other, and a bar
// to step through the lesson. A step whose method the server does not list yet says so, and turns
// live by itself once the server lists it (methodsChanged).
import { keepFormulasFitted } from "../lesson/fitFormulas";
import { renderMarkdown } from "../lesson/markdown";
import { type LessonText, stepText } from "../lesson/sections";
import type { Lesson } from "../types";
import { el } from "../util/dom";
import type { AppContext } from "./appContext";
import { LiveView } from "./liveView";

export function stepHash(lesson: Lesson, index: number): string {
  return `#/${lesson.id}/${lesson.steps[index].id}`;
}

function notBuilt(method: string, panels: string[]): HTMLElement {
  return el(
    "section",
    { class: "live not-built", "data-state": "unavailable", "data-method": method },
    el(
      "div",
      { class: "not-built-card" },
      el("h3", {}, `The method ${method} is not built yet`),
      el("p", {}, `This step shows ${panels.join(", ")} of ${method}, which the server does not offer yet.`),
      el("p", { class: "muted" }, "The page checks every few seconds and starts the step by itself once the server lists the method."),
      el("div", { class: "spinner" }),
    ),
  );
}

export class StepPage {
  readonly element: HTMLElement;
  private live: LiveView | null = null;
  private readonly liveSlot = el("div", { class: "live-slot" });
  private readonly stopFitting: () => void;

  constructor(
    private readonly app: AppContext,
    readonly lesson: Lesson,
    text: LessonText,
    readonly index: number,
  ) {
    const step = lesson.steps[index];
    const bar = this.navigation();
    const article = el("article", { class: "lesson-text" });
    const parts: string[] = [];
    if (index === 0 && text.intro) parts.push(text.intro);
    parts.push(`## ${step.title}\n\n${stepText(lesson, text, index)}`);
    article.innerHTML = renderMarkdown(parts.join("\n\n"));
    for (const p of article.querySelectorAll("p")) {
      if (p.firstElementChild?.tagName === "STRONG" && p.firstElementChild.textContent?.startsWith("Try")) p.classList.add("try");
    }
    if (index === lesson.steps.length - 1 && lesson.meta.references?.length) {
      article.append(el("h3", {}, "References"), el("ul", { class: "references" }, ...lesson.meta.references.map((r) => el("li", {}, r))));
    }
    this.element = el(
      "div",
      { class: "step-page", "data-lesson": lesson.id, "data-step": step.id },
      bar,
      el("div", { class: "step-body" }, el("div", { class: "text-column" }, article), this.liveSlot),
    );
    this.stopFitting = keepFormulasFitted(article);
    this.makeLive();
  }

  get panelCount(): number {
    return this.live?.panelCount ?? 0;
  }

  showPanel(index: number): void {
    this.live?.showLarge(index);
  }

  /** True while the step, or a render it compares with, waits for a method the server lacks. */
  waitsForMethods(): boolean {
    return this.live === null || this.live.waitsForMethods();
  }

  /** The server's method list changed: rebuild the live side if it waits for one. */
  methodsChanged(): void {
    if (this.waitsForMethods()) this.makeLive();
  }

  dispose(): void {
    this.stopFitting();
    this.live?.dispose();
  }

  private makeLive(): void {
    const step = this.lesson.steps[this.index];
    this.live?.dispose();
    this.live = null;
    const schema = this.app.methods.get(step.method);
    if (!schema) {
      this.liveSlot.replaceChildren(notBuilt(step.method, step.panels));
      return;
    }
    this.live = new LiveView(this.app, step, schema);
    this.liveSlot.replaceChildren(this.live.element);
  }

  private navigation(): HTMLElement {
    const { lesson, index } = this;
    const pills = lesson.steps.map((s, i) =>
      el("a", { class: `step-pill ${i === index ? "current" : ""}`, href: stepHash(lesson, i), title: s.title }, String(i + 1)),
    );
    const prev = index > 0 ? stepHash(lesson, index - 1) : undefined;
    const next = index < lesson.steps.length - 1 ? stepHash(lesson, index + 1) : undefined;
    return el(
      "nav",
      { class: "step-bar" },
      el("a", { class: "home", href: "#/", title: "all lessons (Home)" }, "manylights"),
      el("span", { class: "lesson-title" }, lesson.title),
      el("span", { class: "step-title" }, `${index + 1} / ${lesson.steps.length} · ${lesson.steps[index].title}`),
      el("span", { class: "spacer" }),
      el("a", { class: `nav-button ${prev ? "" : "disabled"}`, href: prev, title: "previous step (←)" }, "◀"),
      ...pills,
      el("a", { class: `nav-button ${next ? "" : "disabled"}`, href: next, title: "next step (→)" }, "▶"),
      el("button", { class: "help-button", title: "keys (?)", "data-action": "help" }, "?"),
    );
  }
}

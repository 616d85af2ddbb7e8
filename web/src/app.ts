// The app: loads what the server offers, routes #/lesson/step to a step page (#/ is the lesson
// list), binds the keys, and polls the method list while a step waits for a method being built.
import { api } from "./api";
import { splitBody, type LessonText } from "./lesson/sections";
import { ReferenceLibrary } from "./render/references";
import type { Lesson, MethodSchema } from "./types";
import type { AppContext } from "./ui/appContext";
import { clampExposure } from "./ui/exposureControl";
import { bindKeys, helpOverlay } from "./ui/keyboard";
import { lessonList } from "./ui/lessonList";
import { StepPage, stepHash } from "./ui/stepPage";
import { el } from "./util/dom";
import { Observable } from "./util/observable";

const METHOD_POLL_MS = 4000;

export class App {
  private context: AppContext | null = null;
  private page: StepPage | null = null;
  private readonly lessons = new Map<string, { lesson: Lesson; text: LessonText }>();
  private pollTimer = 0;
  private help: HTMLElement | null = null;
  /** the latest navigation: an older one still loading its lesson gives way to it */
  private navigation = 0;

  constructor(private readonly root: HTMLElement) {}

  async start(): Promise<void> {
    this.root.replaceChildren(el("div", { class: "loading" }, "loading…"));
    try {
      const [methods, lessons, references, benchmarks] = await Promise.all([
        api.methods(),
        api.lessons(),
        api.references().catch(() => []),
        api.benchmarks().catch(() => []),
      ]);
      const byName = new Map(methods.map((m) => [m.name, m] as [string, MethodSchema]));
      this.context = {
        methods: byName,
        references: new ReferenceLibrary(references, byName),
        benchmarks,
        lessons,
        exposure: new Observable(0),
      };
    } catch (error) {
      this.root.replaceChildren(el("div", { class: "fatal" }, `The server did not answer: ${String(error)}`));
      return;
    }
    bindKeys({
      step: (delta) => this.stepBy(delta),
      panel: (index) => this.page?.showPanel(index),
      exposure: (delta) => {
        const exposure = this.context?.exposure;
        if (exposure) exposure.set(delta === null ? 0 : clampExposure(exposure.value + delta));
      },
      home: () => (window.location.hash = "#/"),
      help: () => this.toggleHelp(),
    });
    this.root.addEventListener("click", (event) => {
      if ((event.target as HTMLElement).closest("[data-action=help]")) this.toggleHelp();
    });
    window.addEventListener("hashchange", () => void this.route());
    await this.route();
  }

  private async lesson(id: string): Promise<{ lesson: Lesson; text: LessonText }> {
    let entry = this.lessons.get(id);
    if (!entry) {
      const lesson = await api.lesson(id);
      entry = { lesson, text: splitBody(lesson.body) };
      this.lessons.set(id, entry);
    }
    return entry;
  }

  private async route(): Promise<void> {
    const context = this.context;
    if (!context) return;
    const [lessonId, stepId] = window.location.hash.replace(/^#\/?/, "").split("/").map(decodeURIComponent);
    const navigation = ++this.navigation;
    this.page?.dispose();
    this.page = null;
    if (!lessonId) {
      const details = new Map<string, Lesson>();
      await Promise.all(context.lessons.map(async (s) => details.set(s.id, (await this.lesson(s.id)).lesson)));
      if (navigation !== this.navigation) return;
      this.root.replaceChildren(lessonList(context.lessons, details));
      document.title = "manylights";
      return;
    }
    let entry: { lesson: Lesson; text: LessonText };
    try {
      entry = await this.lesson(lessonId);
    } catch (error) {
      if (navigation === this.navigation) {
        this.root.replaceChildren(el("div", { class: "fatal" }, `No lesson ${lessonId}: ${String(error)}`));
      }
      return;
    }
    if (navigation !== this.navigation) return;
    const { lesson, text } = entry;
    if (lesson.steps.length === 0) {
      this.root.replaceChildren(el("div", { class: "fatal" }, `The lesson ${lesson.title} has no steps${lesson.error ? `: ${lesson.error}` : ""}`));
      return;
    }
    const index = Math.max(0, lesson.steps.findIndex((s) => s.id === stepId));
    if (lesson.steps[index].id !== stepId) {
      window.history.replaceState(null, "", stepHash(lesson, index));
    }
    this.page = new StepPage(context, lesson, text, index);
    this.root.replaceChildren(this.page.element);
    document.title = `${lesson.steps[index].title} · ${lesson.title} · manylights`;
    this.pollMethods();
  }

  private stepBy(delta: number): void {
    const page = this.page;
    const context = this.context;
    if (!page || !context) return;
    const { lesson, index } = page;
    const next = index + delta;
    if (next >= 0 && next < lesson.steps.length) {
      window.location.hash = stepHash(lesson, next);
      return;
    }
    // past the ends: the next lesson's first step, the previous lesson's last
    const order = context.lessons.map((l) => l.id);
    const neighbour = order[order.indexOf(lesson.id) + Math.sign(delta)];
    if (!neighbour) return;
    void this.lesson(neighbour).then(({ lesson: other }) => {
      if (other.steps.length) window.location.hash = stepHash(other, delta > 0 ? 0 : other.steps.length - 1);
    });
  }

  /** While the page waits for a method, ask the server again now and then. */
  private pollMethods(): void {
    window.clearTimeout(this.pollTimer);
    if (!this.page?.waitsForMethods()) return;
    this.pollTimer = window.setTimeout(async () => {
      const context = this.context;
      if (!context) return;
      try {
        const methods = await api.methods();
        const added = methods.filter((m) => !context.methods.has(m.name));
        for (const m of methods) context.methods.set(m.name, m);
        if (added.length) this.page?.methodsChanged();
      } catch {
        /* the server is away for a moment: ask again later */
      }
      this.pollMethods();
    }, METHOD_POLL_MS);
  }

  private toggleHelp(): void {
    if (this.help) {
      this.help.remove();
      this.help = null;
      return;
    }
    this.help = helpOverlay(() => this.toggleHelp());
    document.body.append(this.help);
  }
}

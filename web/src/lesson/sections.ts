// A lesson body cut into its parts (lessons/README.md, "Body"): the introduction (after the "# "
// title, before the first "## ") and one "## " section per step, matched to the step by its title.
import type { Lesson } from "../types";

export interface LessonText {
  intro: string;
  sections: Map<string, string>;
}

export function splitBody(body: string): LessonText {
  const lines = body.split(/\r?\n/);
  const intro: string[] = [];
  const sections = new Map<string, string>();
  let title: string | null = null;
  let current: string[] = intro;
  let fence = false;
  for (const line of lines) {
    if (/^\s*(```|~~~)/.test(line)) fence = !fence;
    if (!fence && /^## /.test(line)) {
      if (title !== null) sections.set(title, current.join("\n"));
      title = line.slice(3).trim();
      current = [];
      continue;
    }
    if (!fence && title === null && /^# /.test(line)) continue; // the lesson's title, shown apart
    current.push(line);
  }
  if (title !== null) sections.set(title, current.join("\n"));
  return { intro: intro.join("\n").trim(), sections };
}

/** The Markdown of step `index`: its section by title, else the section in the same place. */
export function stepText(lesson: Lesson, text: LessonText, index: number): string {
  const step = lesson.steps[index];
  const byTitle = text.sections.get(step.title);
  if (byTitle !== undefined) return byTitle;
  return [...text.sections.values()][index] ?? "";
}

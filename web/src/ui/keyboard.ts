// The keys of a step page: ← → steps (across lessons at the ends), 1–9 the large panel, + − 0 the
// exposure, Home the lesson list, ? this help. Keys typed into a form field are the field's.
import { el } from "../util/dom";

export interface KeyActions {
  step(delta: number): void;
  panel(index: number): void;
  exposure(delta: number | null): void;
  home(): void;
  help(): void;
}

export const KEY_HELP: [string, string][] = [
  ["← →", "previous / next step"],
  ["1 … 9", "show that panel large"],
  ["+ −", "exposure up / down"],
  ["0", "exposure back to 0"],
  ["Home", "all lessons"],
  ["?", "these keys"],
];

export function helpOverlay(close: () => void): HTMLElement {
  const overlay = el(
    "div",
    { class: "help-overlay" },
    el("div", { class: "help-card" }, el("h3", {}, "Keys"), el("table", {}, ...KEY_HELP.map(([k, what]) => el("tr", {}, el("td", {}, el("kbd", {}, k)), el("td", {}, what))))),
  );
  overlay.addEventListener("click", close);
  return overlay;
}

export function bindKeys(actions: KeyActions): () => void {
  const onKey = (event: KeyboardEvent): void => {
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    const target = event.target as HTMLElement | null;
    const typing = target && (target.tagName === "SELECT" || target.tagName === "TEXTAREA" || (target.tagName === "INPUT" && (target as HTMLInputElement).type !== "range" && (target as HTMLInputElement).type !== "checkbox"));
    if (typing) return;
    // a focused slider keeps its own arrows
    if (target?.tagName === "INPUT" && (event.key === "ArrowLeft" || event.key === "ArrowRight")) return;
    let handled = true;
    if (event.key === "ArrowRight" || event.key === "PageDown") actions.step(1);
    else if (event.key === "ArrowLeft" || event.key === "PageUp") actions.step(-1);
    else if (/^[1-9]$/.test(event.key)) actions.panel(Number(event.key) - 1);
    else if (event.key === "+" || event.key === "=") actions.exposure(0.5);
    else if (event.key === "-" || event.key === "_") actions.exposure(-0.5);
    else if (event.key === "0") actions.exposure(null);
    else if (event.key === "Home") actions.home();
    else if (event.key === "?") actions.help();
    else handled = false;
    if (handled) event.preventDefault();
  };
  window.addEventListener("keydown", onKey);
  return () => window.removeEventListener("keydown", onKey);
}

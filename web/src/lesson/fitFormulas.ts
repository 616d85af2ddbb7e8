// Display formulas wider than the text column are scaled down to fit (to 75% at least, then they
// scroll), so that a formula reads whole on a projector's narrow column too.
const SMALLEST = 0.75;

export function fitFormulas(root: HTMLElement): void {
  for (const display of root.querySelectorAll<HTMLElement>(".katex-display")) {
    const formula = display.firstElementChild as HTMLElement | null;
    if (!formula) continue;
    formula.style.fontSize = "";
    const available = display.clientWidth;
    const needed = formula.scrollWidth;
    if (available > 0 && needed > available) {
      formula.style.fontSize = `${Math.max(SMALLEST, available / needed) * 100}%`;
    }
  }
}

/** Fits now and whenever the element changes size; returns the way to stop. */
export function keepFormulasFitted(root: HTMLElement): () => void {
  const observer = new ResizeObserver(() => fitFormulas(root));
  observer.observe(root);
  return () => observer.disconnect();
}

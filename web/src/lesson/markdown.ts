// A lesson's Markdown with TeX (lessons/README.md): `$…$` inline within a paragraph, `$$…$$` display,
// `\$` a literal dollar. The formulas are taken out before Markdown sees them (so that `_` and `*`
// inside TeX stay TeX), rendered by KaTeX, and put back into the HTML.
import katex from "katex";
import { Marked } from "marked";

const OPEN = "\uE000";
const CLOSE = "\uE001";
const DOLLAR = "\uE002";

interface Formula {
  tex: string;
  display: boolean;
}

/** The text with each formula replaced by a token, and the formulas. */
export function extractMath(text: string): { text: string; formulas: Formula[] } {
  const formulas: Formula[] = [];
  const token = (tex: string, display: boolean): string => {
    formulas.push({ tex, display });
    return `${OPEN}${formulas.length - 1}${CLOSE}`;
  };
  const escaped = text.replace(/\\\$/g, DOLLAR);
  const withDisplay = escaped.replace(/\$\$([\s\S]+?)\$\$/g, (_, tex: string) => token(tex.trim(), true));
  // inline: no blank line inside (a formula stays within one paragraph)
  const withInline = withDisplay.replace(/\$((?:[^$\n]|\n(?!\s*\n))+?)\$/g, (_, tex: string) => token(tex, false));
  return { text: withInline, formulas };
}

const marked = new Marked({ gfm: true, breaks: false });

function renderFormula(formula: Formula): string {
  return katex.renderToString(formula.tex.replace(new RegExp(DOLLAR, "g"), "\\$"), {
    displayMode: formula.display,
    throwOnError: false,
    output: "html",
  });
}

export function renderMarkdown(source: string): string {
  const { text, formulas } = extractMath(source);
  const html = marked.parse(text, { async: false });
  return html
    .replace(new RegExp(`${OPEN}(\\d+)${CLOSE}`, "g"), (_, i: string) => renderFormula(formulas[Number(i)]))
    .replace(new RegExp(DOLLAR, "g"), "$");
}

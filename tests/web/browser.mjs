// Shared by the browser tests: Debian's Chromium started headless by playwright-core (never a
// browser download), a page that records console errors, and pixel checks of the UI's canvases.
import assert from "node:assert/strict";
import { after, before } from "node:test";
import { chromium } from "playwright-core";

export const BASE = process.env.ML_WEB_URL ?? "http://127.0.0.1:8000";
export const SCREENSHOTS = process.env.ML_SCREENSHOTS ?? "";
const EXECUTABLE = process.env.ML_CHROMIUM ?? "/usr/bin/chromium";

export async function launch() {
  // playwright-core starts Chromium with a fresh temporary --user-data-dir of its own
  return chromium.launch({
    executablePath: EXECUTABLE,
    headless: true,
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      // WebGL (the 3D view) on the CPU, without the deprecation warning of the automatic fallback
      "--enable-unsafe-swiftshader",
    ],
  });
}

/** A page at 1280×720 whose console errors and uncaught exceptions are collected in `errors`. */
export async function openPage(browser, viewport = { width: 1280, height: 720 }) {
  const page = await browser.newPage({ viewport });
  const errors = [];
  page.on("console", (message) => {
    if (message.type() === "error") errors.push(`console: ${message.text()}`);
  });
  page.on("pageerror", (error) => errors.push(`exception: ${error.message}`));
  return { page, errors };
}

export async function getJson(path) {
  const response = await fetch(`${BASE}/${path}`);
  if (!response.ok) throw new Error(`${path}: ${response.status}`);
  return response.json();
}

/** Statistics of a 2D canvas: a hash of its pixels and how far from blank it is. */
export async function canvasStats(locator) {
  return locator.evaluate((canvas) => {
    const g = canvas.getContext("2d");
    const { width, height } = canvas;
    const data = g.getImageData(0, 0, width, height).data;
    let hash = 0;
    let sum = 0;
    let sum2 = 0;
    for (let i = 0; i < data.length; i++) {
      if (i % 4 === 3) continue;
      hash = (hash * 31 + data[i]) >>> 0;
      sum += data[i];
      sum2 += data[i] * data[i];
    }
    const n = (data.length / 4) * 3;
    const mean = sum / n;
    return { width, height, hash, mean, std: Math.sqrt(Math.max(0, sum2 / n - mean * mean)) };
  });
}

export function nonBlank(stats) {
  return stats.width > 1 && stats.height > 1 && stats.std > 2;
}

/** Waits until a step page is live and every panel says it shows its content (or that a method
 *  it compares with is not built yet). */
export async function waitForStep(page, timeout) {
  await page.waitForFunction(
    () => {
      const live = document.querySelector(".live");
      if (!live || live.classList.contains("not-built")) return false;
      if (Number(live.dataset.frames ?? 0) < 1) return false;
      return [...live.querySelectorAll(".panel-card .panel-content")].every(
        (p) => p.dataset.ready === "true" || (p.dataset.note ?? "").includes("not built"),
      );
    },
    null,
    { timeout, polling: 100 },
  );
}

/** Why each panel of the page is not ready (for failure messages). */
export async function panelStates(page) {
  return page.evaluate(() =>
    [...document.querySelectorAll(".panel-card")].map((card) => {
      const content = card.querySelector(".panel-content");
      return `${card.dataset.panel}: ready=${content?.dataset.ready} ${content?.dataset.note ?? ""}`;
    }),
  );
}

/** A test file's browser and page, on the lesson list: node:test hooks start them before its tests
 *  (then `opened({ browser, page, errors })`) and close them after, failing on any console error
 *  then unless `errorsFail` is false. */
export function usePage(opened, { errorsFail = true } = {}) {
  let browser;
  let errors = [];
  before(async () => {
    browser = await launch();
    const ui = await openPage(browser);
    errors = ui.errors;
    await ui.page.goto(`${BASE}/#/`);
    await ui.page.waitForSelector(".lesson-card");
    opened({ browser, ...ui });
  });
  after(async () => {
    await browser?.close();
    if (errorsFail) assert.deepEqual(errors, [], "console errors");
  });
}

/** Goes to a step by its hash (#/lesson/step) and waits until every panel shows its content. */
export async function openStep(page, hash, timeout) {
  await page.evaluate((h) => (window.location.hash = h), hash);
  await page.waitForSelector(`.step-page[data-step="${hash.split("/")[2]}"]`);
  await waitForStep(page, timeout);
}

/** The live view's state: its data-* attributes (generation, frames, state, large). */
export async function liveState(page) {
  return page.locator(".live").evaluate((live) => ({ ...live.dataset }));
}

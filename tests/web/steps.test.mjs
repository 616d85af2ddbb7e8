// Every step of every lesson: it loads with no console error, shows a non-blank image (or its
// panels' content) within a bounded time where its method is registered, and says "not built yet"
// where it is not; every buffer panel shows its buffer. A screenshot of each step is kept.
import assert from "node:assert/strict";
import { after, before, describe, test } from "node:test";
import path from "node:path";
import { BASE, SCREENSHOTS, canvasStats, getJson, launch, nonBlank, openPage, panelStates, waitForStep } from "./browser.mjs";

const STEP_TIMEOUT_MS = 45000;
const BUFFER_PANELS = new Set([
  "color", "direct", "indirect", "albedo", "normal", "depth", "vpls", "shadow_maps", "rsm_flux",
  "rsm_normal", "rsm_position", "rsm_samples", "disc_points", "delaunay", "voronoi", "ism_points",
  "ism_atlas", "pullpush_levels", "paths", "missing_energy", "error", "rsm", "disc", "pullpush",
]);
const IMAGE_PANELS = new Set(["image", "reference-wipe", "difference", "gallery"]);

const lessons = [];
for (const summary of await getJson("api/lessons")) lessons.push(await getJson(`api/lessons/${summary.id}`));
const methods = new Set((await getJson("api/methods")).map((m) => m.name));

let browser;
let page;
let errors;

before(async () => {
  browser = await launch();
  ({ page, errors } = await openPage(browser));
  await page.goto(`${BASE}/#/`);
  await page.waitForSelector(".lesson-card");
});

after(async () => {
  await browser?.close();
});

test("the lesson list shows every lesson", async () => {
  assert.equal(await page.locator(".lesson-card").count(), lessons.length);
  assert.deepEqual(errors, []);
});

for (const lesson of lessons) {
  describe(lesson.id, () => {
    for (const step of lesson.steps) {
      test(`${step.id} (${step.method})`, async () => {
        errors.length = 0;
        await page.evaluate((hash) => (window.location.hash = hash), `#/${lesson.id}/${step.id}`);
        await page.waitForSelector(`.step-page[data-step="${step.id}"][data-lesson="${lesson.id}"]`);
        if (!methods.has(step.method)) {
          const card = page.locator(".live.not-built");
          await card.waitFor({ timeout: 5000 });
          assert.match(await card.innerText(), /not built yet/);
        } else {
          try {
            await waitForStep(page, STEP_TIMEOUT_MS);
          } catch (error) {
            throw new Error(`${error.message}\n${(await panelStates(page)).join("\n")}\n${errors.join("\n")}`);
          }
          // a non-blank image in the step's image panels (each one that has its images)
          const shown = step.panels.filter((p) => IMAGE_PANELS.has(p));
          for (const name of shown) {
            const note = await page.locator(`.panel-card[data-panel="${name}"] .panel-content`).getAttribute("data-note");
            if ((note ?? "").includes("not built")) continue; // it compares with a method being built
            const canvases = page.locator(`.panel-card[data-panel="${name}"] .image-canvas`);
            const count = await canvases.count();
            assert.ok(count > 0, `${name}: no image`);
            const stats = await canvasStats(canvases.first());
            assert.ok(nonBlank(stats), `${name}: the image is blank (${JSON.stringify(stats)})`);
          }
          // every buffer panel shows its buffer: each of its views drew something not blank
          for (const name of step.panels.filter((p) => BUFFER_PANELS.has(p))) {
            const card = page.locator(`.panel-card[data-panel="${name}"]`);
            assert.equal(await card.locator(".panel-content").getAttribute("data-ready"), "true", `${name}: not shown`);
            for (const canvas of await card.locator("canvas").all()) {
              const stats = await canvasStats(canvas);
              assert.ok(nonBlank(stats), `${name}: a blank canvas (${JSON.stringify(stats)})`);
            }
          }
        }
        if (SCREENSHOTS) await page.screenshot({ path: path.join(SCREENSHOTS, `${lesson.id}--${step.id}.png`) });
        assert.deepEqual(errors, [], "console errors");
      });
    }
  });
}

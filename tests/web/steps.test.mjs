// Every step of every lesson: it loads with no console error, shows a non-blank image (or its
// panels' content) within a bounded time where its method is registered, and says "not built yet"
// where it is not; every buffer panel shows its buffer and the buffer's declared line of help. Where
// the step offers a pixel control (path_pixel, rsm_pixel), a click on the image sets it (at the pixel
// a Try claim of the step sets, else at a spot of the image) and the step shows its content again.
// A screenshot of each step is kept (after the click, where there is one).
import assert from "node:assert/strict";
import { describe, test } from "node:test";
import path from "node:path";
import { SCREENSHOTS, canvasStats, getJson, nonBlank, panelStates, usePage, waitForStep } from "./browser.mjs";

const STEP_TIMEOUT_MS = 45000;
const BUFFER_PANELS = new Set([
  "color", "direct", "indirect", "albedo", "normal", "depth", "vpls", "shadow_maps", "rsm_flux",
  "rsm_normal", "rsm_position", "rsm_samples", "disc_points", "delaunay", "voronoi", "ism_points",
  "ism_atlas", "pullpush_levels", "paths", "missing_energy", "error", "rsm", "disc", "pullpush",
  "rsm_pixel_samples", "rsm_recomputed", "ism_atlas_raw", "ism_tile", "indirect_unfiltered",
]);
/** where a step's pixel control is clicked when no Try claim of the step names a pixel */
const DEFAULT_CLICK = [0.3, 0.62];
const IMAGE_PANELS = new Set(["image", "reference-wipe", "difference", "gallery"]);

const lessons = [];
for (const summary of await getJson("api/lessons")) lessons.push(await getJson(`api/lessons/${summary.id}`));
const schemas = new Map((await getJson("api/methods")).map((m) => [m.name, m]));
const methods = new Set(schemas.keys());

/** The step's pixel control, and where to click it: the pixel a Try claim sets (as a fraction of the
 *  step's image), else DEFAULT_CLICK. */
function pixelControl(step) {
  const schema = schemas.get(step.method);
  const spec = schema?.params.find((p) => p.type === "pixel" && step.controls.includes(p.name));
  if (!spec) return null;
  const claim = (step.try ?? []).find((c) => Array.isArray(c?.set?.[spec.name]));
  const width = step.params.width ?? schema.params.find((p) => p.name === "width")?.default ?? 256;
  const height = step.params.height ?? schema.params.find((p) => p.name === "height")?.default ?? 256;
  const at = claim ? [(claim.set[spec.name][0] + 0.5) / width, (claim.set[spec.name][1] + 0.5) / height] : DEFAULT_CLICK;
  return { name: spec.name, at };
}

/** Clicks the image at `at` (fractions) and waits for the render of the new pixel. */
async function clickPixel(page, control) {
  const live = page.locator(".live");
  const generation = Number(await live.getAttribute("data-generation"));
  const output = page.locator(`.control[data-param="${control.name}"] output`);
  const shownBefore = await output.innerText();
  const canvas = page.locator('.panel-card[data-panel="image"] .image-canvas');
  const box = await canvas.boundingBox();
  await canvas.click({ position: { x: box.width * control.at[0], y: box.height * control.at[1] } });
  await page.waitForFunction(
    (g) => Number(document.querySelector(".live").dataset.generation) > g,
    generation,
    { timeout: STEP_TIMEOUT_MS, polling: 100 },
  );
  const shown = await output.innerText();
  assert.match(shown, /^\(\d+, \d+\)$/, `${control.name}: the control shows ${shown}`);
  assert.notEqual(shown, shownBefore, `${control.name}: the click did not move the pixel`);
  assert.equal(await page.locator('.panel-card[data-panel="image"] .pixel-marker').isVisible(), true, "no marker on the image");
}

let page;
let errors;
usePage((ui) => ({ page, errors } = ui), { errorsFail: false });  // each test asserts its own step's errors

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
          const control = pixelControl(step);
          if (control) {
            assert.ok(step.panels.includes("image"), `${control.name} is a control but the step has no image panel to click`);
            await clickPixel(page, control);
            try {
              await waitForStep(page, STEP_TIMEOUT_MS);
            } catch (error) {
              throw new Error(`after the click: ${error.message}\n${(await panelStates(page)).join("\n")}`);
            }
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
          // a panel of one declared buffer shows the buffer's declared line of help
          const declared = schemas.get(step.method)?.buffers ?? [];
          for (const name of step.panels) {
            const spec = declared.find((b) => b.name === name);
            if (!spec) continue;
            const help = await page.locator(`.panel-card[data-panel="${name}"] .buffer-help`).allTextContents();
            assert.ok(help.some((h) => h.includes(spec.help)), `${name}: its help line is not shown (${JSON.stringify(help)})`);
          }
        }
        if (SCREENSHOTS) await page.screenshot({ path: path.join(SCREENSHOTS, `${lesson.id}--${step.id}.png`) });
        assert.deepEqual(errors, [], "console errors");
      });
    }
  });
}

// Interacting with a step: a slider brings a new frame, the A/B wipe and the difference view change
// their pixels, the keys step through the lesson, pick the large panel and change the exposure.
import assert from "node:assert/strict";
import { test } from "node:test";
import { BASE, canvasStats, liveState, openPage, openStep, usePage, waitForStep } from "./browser.mjs";

const TIMEOUT_MS = 30000;
let browser;
let page;
usePage((ui) => ({ browser, page } = ui));

const open = (hash) => openStep(page, hash, TIMEOUT_MS);
const liveData = () => liveState(page);

test("moving a slider brings a new frame", async () => {
  await open("#/01-path-integral/three-point");
  const image = page.locator('.panel-card[data-panel="image"] .image-canvas');
  const before = await liveData();
  const pixels = await canvasStats(image);
  const slider = page.locator('.control[data-param="max_depth"] input[type="range"]');
  await slider.focus();
  for (let i = 0; i < 5; i++) await page.keyboard.press("ArrowLeft");
  await page.waitForFunction(
    (generation) => {
      const live = document.querySelector(".live");
      return Number(live.dataset.generation) > generation && Number(live.dataset.frames) > 0 && live.dataset.state === "done";
    },
    Number(before.generation),
    { timeout: TIMEOUT_MS },
  );
  assert.equal(await page.locator('.control[data-param="max_depth"] output').innerText(), "3");
  const after = await canvasStats(image);
  assert.notEqual(after.hash, pixels.hash, "the image did not change");
});

test("the A/B wipe changes pixels when dragged", async () => {
  await open("#/01-path-integral/measurement");
  await page.waitForFunction(() => document.querySelector('.panel-card[data-panel="reference-wipe"] .panel-content').dataset.note === "", null, { timeout: TIMEOUT_MS });
  const canvas = page.locator('.panel-card[data-panel="reference-wipe"] .image-canvas');
  const before = await canvasStats(canvas);
  const box = await canvas.boundingBox();
  await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.1, box.y + box.height / 2, { steps: 4 });
  await page.mouse.up();
  await page.waitForFunction(() => Number(document.querySelector(".wipe-panel").dataset.wipe) < 0.2);
  await page.waitForTimeout(100);
  const moved = await canvasStats(canvas);
  assert.notEqual(moved.hash, before.hash, "the wipe did not change the image");
});

test("the difference view changes pixels with its range and mode", async () => {
  await open("#/01-path-integral/measurement");
  const card = page.locator('.panel-card[data-panel="difference"]');
  const canvas = card.locator(".image-canvas");
  const before = await canvasStats(canvas);
  await card.locator("button", { hasText: "−" }).click();
  await page.waitForFunction(() => document.querySelector(".difference-panel").dataset.zoom === "-1");
  await page.waitForTimeout(100);
  const finer = await canvasStats(canvas);
  assert.notEqual(finer.hash, before.hash, "a finer range did not change the image");
  await card.locator("select").selectOption("relative");
  await page.waitForTimeout(150);
  const relative = await canvasStats(canvas);
  assert.notEqual(relative.hash, finer.hash, "the relative mode did not change the image");
});

test("the keyboard steps through the lesson, picks panels and sets the exposure", async () => {
  await open("#/01-path-integral/three-point");
  await page.locator("body").click({ position: { x: 5, y: 300 } }); // no slider focused
  await page.keyboard.press("ArrowRight");
  await page.waitForSelector('.step-page[data-step="measurement"]');
  assert.match(page.url(), /#\/01-path-integral\/measurement$/);
  await page.keyboard.press("ArrowLeft");
  await page.waitForSelector('.step-page[data-step="three-point"]');
  await waitForStep(page, TIMEOUT_MS);
  assert.equal((await liveData()).large, "image");
  await page.keyboard.press("3");
  assert.equal((await liveData()).large, "stages");
  await page.keyboard.press("1");
  assert.equal((await liveData()).large, "image");
  const image = page.locator('.panel-card[data-panel="image"] .image-canvas');
  const before = await canvasStats(image);
  await page.keyboard.press("+");
  await page.keyboard.press("+");
  await page.waitForTimeout(150);
  assert.match(await page.locator(".control.exposure output").innerText(), /\+1\.00 EV/);
  const brighter = await canvasStats(image);
  assert.ok(brighter.mean > before.mean, "a higher exposure did not brighten the image");
  await page.keyboard.press("0");
  assert.match(await page.locator(".control.exposure output").innerText(), /\+0\.00 EV/);
  // past the last step: the next lesson's first step
  await page.evaluate(() => (window.location.hash = "#/01-path-integral/solid-angle-to-area"));
  await page.waitForSelector('.step-page[data-step="solid-angle-to-area"]');
  await page.keyboard.press("ArrowRight");
  await page.waitForSelector('.step-page[data-lesson="02-instant-radiosity"][data-step="two-phases"]');
});

test("a step whose method is not listed says so, and turns live once the server lists it", async () => {
  const other = await openPage(browser);
  let listed = false;
  await other.page.route("**/api/methods", async (route) => {
    const response = await route.fetch();
    const methods = await response.json();
    await route.fulfill({ response, json: listed ? methods : methods.filter((m) => m.name !== "ir") });
  });
  await other.page.goto(`${BASE}/#/02-instant-radiosity/two-phases`);
  const card = other.page.locator(".live.not-built");
  await card.waitFor({ timeout: TIMEOUT_MS });
  assert.match(await card.innerText(), /The method ir is not built yet/);
  listed = true;
  await waitForStep(other.page, TIMEOUT_MS);
  assert.equal(await other.page.locator(".live").getAttribute("data-method"), "ir");
  await other.page.close();
  assert.deepEqual(other.errors, [], "console errors");
});

test("lesson 10: the 3D view draws the light tree's cut at tree_level and the pixel's cut as boxes", async () => {
  await open("#/10-lightcuts/light-tree");
  const view = page.locator(".scene3d-panel");
  // tree_level 5: at most 32 nodes (fewer where a leaf ends above level 5), each drawn as a box
  const tree = Number(await view.getAttribute("data-boxes"));
  assert.ok(tree > 1 && tree <= 32, `light tree boxes: ${tree}`);
  assert.match(await view.locator(".buffer-caption").innerText(), new RegExp(`the light tree at level 5: ${tree} nodes`));
  await open("#/10-lightcuts/cut");
  const table = page.locator('.panel-card[data-panel="cut"]');
  const cutShown = async () => {
    const rows = Number((await table.innerText()).match(/cut · (\d+) table/)?.[1] ?? -1);
    const caption = await page.locator(".scene3d-panel .buffer-caption").innerText();
    return { rows, boxes: Number(await page.locator(".scene3d-panel").getAttribute("data-cut-boxes")), caption };
  };
  // every node of the cut (the cut panel's rows) is a box in the 3D view, coloured by its bound
  const before = await cutShown();
  assert.ok(before.rows > 1, JSON.stringify(before));
  assert.equal(before.boxes, before.rows, JSON.stringify(before));
  assert.match(before.caption, new RegExp(`the cut of pixel \\(\\d+, \\d+\\): ${before.rows} nodes`));
  assert.match(await page.locator(".scene3d-panel .path-legend").innerText(), /bound \/ pixel/);
  // a click on the image moves cut_pixel: the view draws the new pixel's cut, not the last one's
  const generation = Number((await liveData()).generation);
  const canvas = page.locator('.panel-card[data-panel="image"] .image-canvas');
  const box = await canvas.boundingBox();
  await canvas.click({ position: { x: box.width * 0.85, y: box.height * 0.93 } });
  await page.waitForFunction((g) => Number(document.querySelector(".live").dataset.generation) > g, generation);
  await waitForStep(page, TIMEOUT_MS);
  const after = await cutShown();
  assert.notEqual(after.caption, before.caption);
  assert.equal(after.boxes, after.rows, JSON.stringify(after));
});

test("the stage panel names the GL device, and says when it is a software rasteriser", async () => {
  await open("#/05-vpl-shadow-maps/hemicube");
  const device = page.locator('.panel-card[data-panel="stages"] .stages-device');
  await device.waitFor({ timeout: TIMEOUT_MS });
  const text = await device.innerText();
  // this machine and CI render on Mesa's llvmpipe; a GPU's renderer string reads "GPU"
  assert.match(text, /^GL on .+: (software, a rasteriser on the CPU|GPU)/);
  if (/llvmpipe/.test(text)) assert.match(text, /software/);
});

test("the page fits a projector (1280×720) and a laptop (1440×900) without overflowing", async () => {
  for (const viewport of [{ width: 1280, height: 720 }, { width: 1440, height: 900 }]) {
    await page.setViewportSize(viewport);
    await open("#/03-clamping/bias-compensation");
    const overflow = await page.evaluate(() => ({
      x: document.documentElement.scrollWidth - window.innerWidth,
      y: document.documentElement.scrollHeight - window.innerHeight,
    }));
    assert.deepEqual(overflow, { x: 0, y: 0 }, `the page scrolls at ${viewport.width}×${viewport.height}`);
  }
  await page.setViewportSize({ width: 1280, height: 720 });
});

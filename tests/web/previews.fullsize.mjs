// A costly method's preview in the browser, at the lessons' own sizes (a preview needs a frame of
// more than twice its 96 x 96 pixels): run by tests/python/test_web_ui.py against a server without
// the small limits of the *.test.mjs files' server.
import assert from "node:assert/strict";
import { test } from "node:test";
import { liveState, openStep, usePage, waitForStep } from "./browser.mjs";

const TIMEOUT_MS = 60000;
let page;
usePage((ui) => (page = ui.page));

const open = (hash) => openStep(page, hash, TIMEOUT_MS);
const liveData = () => liveState(page);

test("a new shadow-map projection previews the VPLs whose maps it can afford, tagged as a preview", async () => {
  await open("#/05-vpl-shadow-maps/against-rays");
  const panel = '.panel-card[data-panel="image"]';
  // every tag the image panel shows from here on, with whether the panel called itself a preview
  await page.evaluate((sel) => {
    const card = document.querySelector(sel);
    window.__notes = [];
    new MutationObserver(() => {
      const content = card.querySelector(".panel-content");
      window.__notes.push({ note: card.querySelector(".image-note").textContent, preview: content.dataset.preview });
    }).observe(card, { subtree: true, childList: true, characterData: true, attributes: true });
  }, panel);
  const generation = Number((await liveData()).generation);
  await page.locator('.control[data-param="shadow_map"] select').selectOption("hemicube");
  await page.waitForFunction((g) => Number(document.querySelector(".live").dataset.generation) > g, generation);
  await waitForStep(page, TIMEOUT_MS);
  const notes = await page.evaluate(() => window.__notes);
  const previews = notes.filter((n) => n.preview === "true" && /^preview /.test(n.note));
  assert.ok(previews.length > 0, JSON.stringify(notes));
  // every map is new: 256 VPLs' hemicubes, 1280 renders of 256^2 texels, some 1 s on llvmpipe (the
  // test's caller says whether the GL device is a software one): the preview gathers the first VPLs
  const fewer = previews.map((n) => n.note.match(/, (\d+) of 256 VPLs$/)).find(Boolean);
  if (process.env.ML_GL_SOFTWARE === "1") assert.ok(fewer && Number(fewer[1]) < 256, JSON.stringify(previews));
  assert.equal(await page.locator(`${panel} .panel-content`).evaluate((content) => content.dataset.preview), "false");
  assert.doesNotMatch(await page.locator(`${panel} .image-note`).innerText(), /preview/);
});

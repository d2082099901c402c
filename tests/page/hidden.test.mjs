// A page in a background tab draws no frames. The results' task queue runs one piece per frame
// while the page is shown (www/dom.js), so a hidden page must run its pieces without frames,
// and a page hidden while a piece waits for a frame must not leave that piece waiting until
// it is shown again. Headless Chromium never hides a page, so the tests take its frames away
// (`requestAnimationFrame` keeps its callbacks and never calls them) and report the page
// hidden through `document.hidden` and a `visibilitychange` event, as a browser does.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { pageReady, runStudy, setBudget, until } from "./helpers.mjs";

// The study's charts a small study without the sweep draws through the queue: ks and cs, the
// convergence, the restarts of each of the 7 searches, Figure 14 a–e, the road and its PSD.
const QUEUED_CHARTS = 2 + 1 + 7 + 5 + 1 + 1;

/** In the page: how many of the study's charts have a canvas (charts drawn on request are
 * not the study's), once at least `n` have; otherwise false. */
const chartsDrawn = (n) => {
  const c = document.querySelectorAll(".chart:not([data-on-demand]) .chart-body canvas").length;
  return c >= n && c;
};

/** Takes the page's frames away: rAF callbacks are kept, never called. */
function stopFrames(page) {
  return page.evaluate(() => {
    window.__framesAsked = [];
    window.requestAnimationFrame = (cb) => window.__framesAsked.push(cb);
  });
}

/** Reports the page hidden, as a browser does when its tab goes to the background. */
function hide(page) {
  return page.evaluate(() => {
    Object.defineProperty(document, "hidden", { configurable: true, get: () => true });
    Object.defineProperty(document, "visibilityState", { configurable: true, get: () => "hidden" });
    document.dispatchEvent(new Event("visibilitychange"));
  });
}

test("a hidden page draws a study's results without frames", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  await setBudget(page, { particles: 6, iterations: 4 });
  await stopFrames(page);
  await hide(page);
  assert.equal(await runStudy(page), "done");
  const drawn = await until(page, chartsDrawn, QUEUED_CHARTS, { timeout: 120_000 });
  assert.ok(drawn >= QUEUED_CHARTS, `${drawn} charts drawn`);
  assertNoErrors(errors);
});

test("results waiting for a frame are drawn once the page is hidden", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  await setBudget(page, { particles: 6, iterations: 4 });
  await stopFrames(page);
  assert.equal(await runStudy(page), "done");
  // The study has ended, and its charts wait for a frame that never comes.
  const waiting = await page.evaluate(() => ({
    asked: window.__framesAsked.length,
    drawn: document.querySelectorAll(".chart:not([data-on-demand]) .chart-body canvas").length,
  }));
  assert.ok(waiting.asked > 0, "no piece asked for a frame");
  assert.ok(waiting.drawn < QUEUED_CHARTS, `${waiting.drawn} charts drawn without a frame while shown`);
  await hide(page);
  const drawn = await until(page, chartsDrawn, QUEUED_CHARTS, { timeout: 120_000 });
  assert.ok(drawn >= QUEUED_CHARTS, `${drawn} charts drawn`);
  assertNoErrors(errors);
});

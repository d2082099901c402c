// Progress moves while a study runs; Cancel stops the workers at once and keeps what finished;
// the pool comes back for the next run.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { atPhase, pageReady, runStudy, setBudget, waitEnded, until } from "./helpers.mjs";

/**
 * Lets everything the cancelled run could still do happen, in event order rather than after a
 * guessed pause: a round trip through the study driver's worker (its replies come in order, so
 * every answer to a message sent before the cancel has been handled when this one arrives),
 * then two frames, so the continuations of those answers have run too. The pool's workers are
 * terminated, so they can send nothing.
 */
async function settled(page) {
  await page.evaluate(async () => {
    await window.trackride.wasmMemory();
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
  });
}

test("progress moves, cancel stops the workers and keeps the finished part", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  const size = await page.evaluate(() => window.trackride.poolSize());
  assert.ok(size >= 1 && size <= 8);
  await until(page, (n) => window.trackride.workerCount() === n, size);
  // Long enough that the fused stage is still running when Cancel lands.
  await setBudget(page, { particles: 20, iterations: 100 });
  await page.click("#run-study");

  await t.test("the progress bars move during the run", async () => {
    await until(page, 
      () => window.trackride.runStatus() === "running" && [...document.querySelectorAll("#progress-table progress")].some((p) => p.value > 0 && p.value < p.max),
    );
    const summary = await page.textContent("#progress-summary");
    assert.match(summary, /evaluations/);
  });

  await t.test("cancel during the fused stage stops every worker", async () => {
    await atPhase(page, "fused", "cancel");
    await waitEnded(page);
    assert.equal(await page.evaluate(() => window.trackride.runStatus()), "cancelled");
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), 0);
    const before = await page.evaluate(() => window.trackride.poolStats());
    await settled(page);
    const after = await page.evaluate(() => window.trackride.poolStats());
    assert.deepEqual(after, before, "no job was sent or finished after the cancel");
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), 0);
  });

  await t.test("the finished part is kept and shown", async () => {
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(report.cancelled, true);
    assert.equal(report.complete, false);
    assert.equal(report.e0.length, 5);
    assert.equal(report.singles.filter(Boolean).length, 5);
    assert.equal(report.table3, null);
    assert.equal(report.equal, null);
    await until(page, () => /Cancelled/.test(document.getElementById("result-status").textContent));
    const e0 = await page.$$eval("#e0-table tbody tr td:nth-child(2)", (tds) => tds.map((td) => td.textContent));
    assert.deepEqual(e0.map(Number), report.e0.map((x) => Number(x.toPrecision(4))));
    await until(page, () => document.querySelector("#res-conv canvas") !== null);
    assert.match(await page.textContent("#status"), /Cancelled/);
    assert.equal(await page.isEnabled("#run-study"), true);
    assert.equal(await page.isDisabled("#cancel-study"), true);
  });

  await t.test("the next run re-spawns the pool and finishes", async () => {
    await setBudget(page, { particles: 6, iterations: 4 });
    assert.equal(await runStudy(page), "done");
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), size);
    assert.ok(await page.evaluate(() => window.trackride.lastReport().table3 !== undefined));
  });

  assertNoErrors(errors);
});

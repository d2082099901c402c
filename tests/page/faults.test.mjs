// A worker that dies or fails is replaced and its job retried once, with the same report as
// a clean run; a job that fails twice ends the run with a clear message and keeps what finished.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { atPhase, pageReady, runStudy, setBudget, waitEnded } from "./helpers.mjs";

test("worker faults: replaced and retried once, then the run stops cleanly", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  await setBudget(page, { particles: 8, iterations: 6 });
  assert.equal(await runStudy(page), "done");
  const clean = await page.evaluate(() => window.trackride.lastReportJson());

  for (const mode of ["die", "throw"]) {
    await t.test(`a job whose worker ${mode === "die" ? "crashes" : "fails"} once is retried, same report`, async () => {
      const before = await page.evaluate(() => window.trackride.poolStats());
      await page.evaluate((m) => window.trackride.injectFault(m, 1), mode);
      assert.equal(await runStudy(page), "done");
      const after = await page.evaluate(() => window.trackride.poolStats());
      assert.equal(after.respawned - before.respawned, 1);
      assert.equal(after.retried - before.retried, 1);
      assert.equal(await page.evaluate(() => window.trackride.lastReportJson()), clean);
      assert.equal(await page.evaluate(() => window.trackride.workerCount()), await page.evaluate(() => window.trackride.poolSize()));
    });
  }

  await t.test("a job that fails twice ends the run and keeps the finished searches", async () => {
    await setBudget(page, { particles: 20, iterations: 100 });
    await page.click("#run-study");
    await atPhase(page, "fused", "die");
    await waitEnded(page);
    assert.equal(await page.evaluate(() => window.trackride.runStatus()), "failed");
    assert.match(await page.textContent("#status"), /failed twice/);
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), 0);
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(report.e0.length, 5);
    assert.equal(report.singles.filter(Boolean).length, 5);
    assert.equal(report.complete, false);
  });

  assertNoErrors(errors);
});

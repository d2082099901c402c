// A worker that dies, fails (test hooks: injectFault "die" / "throw") or is terminated from
// outside mid-study (killWorker) is replaced and its job retried once, with the same report as
// a clean run, and the page stays responsive; a job that fails twice ends the run with a clear
// message and keeps what finished.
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

  await t.test("a worker terminated mid-study is replaced, its job retried, same report; the page stays responsive", async (st) => {
    const before = await page.evaluate(() => window.trackride.poolStats());
    await page.click("#run-study");
    // In the fused stage, the first frame a worker is busy: terminate it from outside. Meanwhile
    // measure what responsiveness means without a clock bound, so a busy machine cannot fail
    // it: the page keeps drawing frames after the kill while the run goes on (the respawn and
    // retry do not hold the main thread), and the page's own long tasks (over 50 ms, from the
    // long-task observer) fill less than three quarters of the run. Core work on the main
    // thread would fill nearly all of it, however slow the machine; drawing the progress and
    // the partial results took about a quarter on a 2-core machine with both cores busy.
    const { held, framesAfterKill, busyMs, runMs } = await page.evaluate(
      () =>
        new Promise((resolve, reject) => {
          let busyMs = 0;
          const observer = new PerformanceObserver((list) => {
            for (const e of list.getEntries()) busyMs += e.duration;
          });
          observer.observe({ type: "longtask" });
          let held = null;
          let framesAfterKill = 0;
          const t0 = performance.now();
          const tick = () => {
            if (held !== null) framesAfterKill += 1;
            if (held === null && window.trackride.progress()?.phase === "fused") held = window.trackride.killWorker();
            if (window.trackride.runStatus() !== "running") {
              const runMs = performance.now() - t0;
              // Entries of the last frames are delivered on the observer's next turn.
              for (const e of observer.takeRecords()) busyMs += e.duration;
              observer.disconnect();
              if (held === null) reject(new Error("no worker was busy in the fused stage"));
              else resolve({ held, framesAfterKill, busyMs, runMs });
            } else requestAnimationFrame(tick);
          };
          tick();
        }),
    );
    assert.ok(held >= 1, `the terminated worker held ${held} tasks`);
    assert.equal(await page.evaluate(() => window.trackride.runStatus()), "done");
    const after = await page.evaluate(() => window.trackride.poolStats());
    assert.equal(after.respawned - before.respawned, 1);
    assert.equal(after.retried - before.retried, 1);
    assert.equal(await page.evaluate(() => window.trackride.lastReportJson()), clean);
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), await page.evaluate(() => window.trackride.poolSize()));
    // The pool's workers and the study driver's: the terminated one is gone.
    assert.equal(page.workers().length, (await page.evaluate(() => window.trackride.poolSize())) + 1, "the terminated worker is gone");
    st.diagnostic(`faulted run: ${runMs.toFixed(0)} ms, ${framesAfterKill} frames after the kill, main-thread long tasks ${busyMs.toFixed(0)} ms`);
    assert.ok(framesAfterKill >= 2, `the page drew ${framesAfterKill} frames between the kill and the end of the run`);
    assert.ok(busyMs < 0.75 * runMs, `the page's own long tasks took ${busyMs.toFixed(0)} ms of the ${runMs.toFixed(0)} ms run`);
  });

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

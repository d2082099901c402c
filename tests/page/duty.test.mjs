// A duty cycle on the page: the panel edits a two-condition mission (a core error lands on the
// field it names), the study runs on the workers and equals `trackride study --duty` bit for
// bit, the per-condition table shows the report's numbers, which obey what the mission's
// definition implies, the sweep draws the single-condition optimum beside the robust design,
// a duty study cancels like any other, and a whole-set-up link restores the duty table in a
// fresh browser.
import assert from "node:assert/strict";
import { mkdtempSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import path from "node:path";
import { test } from "node:test";
import { fmt, INDEX_SHORT } from "../../www/format.js";
import { assertNoErrors, openPage } from "./browser.mjs";
import { atPhase, chartInk, cliStudy, pageReady, runStudy, setBudget, until, waitEnded } from "./helpers.mjs";

// The mission the test edits the panel's example into: shares that do not sum to 1.
const DUTY = [
  { road: "gobi", speed_kmh: 50, share: 3 },
  { road: "iso-c", speed_kmh: 40, share: 0.3 },
];
const BUDGET = { particles: 4, iterations: 3, sweep: true };

/** The numbers a cell shows, as a number (fmt's text read back). */
const num = (text) => Number(text.replace("−", "-"));

test("a duty cycle: edit, run, per-condition table, sweep, share the link", async (t) => {
  const dir = mkdtempSync(path.join(tmpdir(), "trackride-duty-"));
  t.after(() => rmSync(dir, { recursive: true, force: true }));
  const dutyFile = path.join(dir, "duty.json");
  writeFileSync(dutyFile, JSON.stringify(DUTY));
  // The CLI runs while the page loads and studies: they share the two cores, not the result.
  const cli = cliStudy(["--particles", String(BUDGET.particles), "--iterations", String(BUDGET.iterations), "--sweep", "--duty", dutyFile]);

  const { page, errors } = await openPage(t, "/", { contextOptions: { viewport: { width: 1280, height: 8000 } } });
  await pageReady(page);
  assert.equal((await page.evaluate(() => window.trackride.getSetup())).duty, undefined, "off by default");

  await t.test("the panel edits a two-condition duty cycle", async () => {
    await page.check("#f-duty_on");
    await until(page, () => window.trackride.getSetup().duty?.conditions.length === 3);
    await page.click('[aria-label="Remove condition 3"]');
    await until(page, () => window.trackride.getSetup().duty.conditions.length === 2);
    await page.selectOption("#f-duty-conditions-1-road", "iso-c");
    await page.fill("#f-duty-conditions-1-speed_kmh", "40");
    await page.fill("#f-duty-conditions-0-share", "3");
    await setBudget(page, BUDGET);
    const duty = (await page.evaluate(() => window.trackride.getSetup())).duty;
    assert.deepEqual(duty.conditions, DUTY);
    assert.deepEqual(duty.aggregate, ["mean", "worst", "mean", "mean", "mean"]);
    // The shares shown normalised (3/3.3 and 0.3/3.3) and flagged as the weights are.
    // The shown shares follow the core's answer after the form's validation: wait for that
    // answer (the shares shown before the edit are the old ones, not a dash).
    await until(page, () => document.querySelector('[data-duty-share="1"]').textContent === "90.9 %");
    assert.equal(await page.textContent('[data-duty-share="2"]'), "9.1 %");
    assert.match(await page.textContent("#duty-note"), /summed to 3\.3000, not 1, and were normalised/);
  });

  await t.test("the core's refusals land on the field they name", async () => {
    await page.fill("#f-duty-conditions-1-speed_kmh", "500");
    await until(page, () => document.getElementById("f-duty-conditions-1-speed_kmh").getAttribute("aria-invalid") === "true");
    assert.equal(await page.isDisabled("#run-study"), true);
    assert.match(await page.textContent("#setup-problem"), /duty\.conditions\[2\]\.speed_kmh/);
    assert.equal(await page.getAttribute("#f-duty-conditions-0-speed_kmh", "aria-invalid"), null);
    await page.fill("#f-duty-conditions-1-speed_kmh", "40");
    await until(page, () => !document.getElementById("run-study").disabled);
    // Shares that are all zero are the duty cycle's problem as a whole: shown on its table.
    await page.fill("#f-duty-conditions-0-share", "0");
    await page.fill("#f-duty-conditions-1-share", "0");
    await until(page, () => document.getElementById("duty-conditions").classList.contains("invalid"));
    assert.match(await page.textContent("#duty-conditions-err"), /all zero/);
    assert.equal(await page.isDisabled("#run-study"), true);
    await page.fill("#f-duty-conditions-0-share", "3");
    await page.fill("#f-duty-conditions-1-share", "0.3");
    await until(page, () => !document.getElementById("run-study").disabled && !document.getElementById("duty-conditions").classList.contains("invalid"));
  });

  let report;
  await t.test("the study runs and equals `trackride study --duty` bit for bit", async () => {
    assert.equal(await runStudy(page), "done");
    const json = await page.evaluate(() => window.trackride.lastReportJson());
    report = JSON.parse(json);
    assert.equal(report.complete, true);
    assert.equal(report.duty.conditions.length, 2);
    assert.deepEqual(report, await cli);
  });

  await t.test("the per-condition table shows the report's finite numbers", async () => {
    await until(page, () => document.querySelectorAll("#duty-results tbody[data-condition]").length === 2);
    for (const [n, c] of report.duty.conditions.entries()) {
      const shown = await page.$$eval(`#duty-results tbody[data-condition="${n + 1}"] tr[data-index]`, (rows) =>
        Object.fromEntries(rows.map((tr) => [tr.dataset.index, Object.fromEntries([...tr.querySelectorAll("td")].map((td) => [td.dataset.col, td.textContent]))])),
      );
      INDEX_SHORT.forEach((pi, j) => {
        const row = shown[pi];
        for (const col of ["baseline", "robust", "single"]) assert.ok(Number.isFinite(num(row[col])), `${pi} ${col}: ${row[col]}`);
        assert.equal(row.baseline, fmt(c.table3.initial[j]));
        assert.equal(row.robust, fmt(c.table3.equal[j]));
        assert.equal(row.single, fmt(c.single.pi[j]));
        assert.match(row.versus, /^(same|[+−-]\d+\.\d\d% \((gives up|wins)\))$/, row.versus);
        // e0 of the condition is the least over the feasible designs rated there, the
        // robust design among them when it is feasible there.
        assert.ok(c.single.e0[j] <= c.single.pi[j], `${pi}: e0 ≤ the single optimum`);
        if (c.violation[1] === 0) assert.ok(c.single.e0[j] <= c.table3.equal[j], `${pi}: e0 ≤ robust`);
      });
      assert.equal(shown.U.robust, fmt(c.robust_u));
      assert.equal(shown.U.single, fmt(c.single.u));
      // The single-condition optimum is the least U there: the robust design can only give up.
      if (c.violation[1] === 0) assert.ok(c.single.u <= c.robust_u, `condition ${n + 1}: U single ${c.single.u} ≤ robust ${c.robust_u}`);
    }
    // The mission's value is each condition's value aggregated by its rule (mean or worst).
    const share = report.duty.shares.share;
    assert.ok(Math.abs(share[0] - 3 / 3.3) < 1e-15 && report.duty.shares.normalised);
    report.duty.aggregate.forEach((rule, j) => {
      const per = report.duty.conditions.map((c) => c.table3.equal[j]);
      const want = rule === "worst" ? Math.max(...per) : per.reduce((a, x, k) => a + share[k] * x, 0);
      assert.ok(Math.abs(report.table3.equal[j] - want) <= 1e-12 * want, `${INDEX_SHORT[j]} (${rule}): ${report.table3.equal[j]} vs ${want}`);
    });
  });

  await t.test("the sweep charts draw the single-condition optimum beside the robust design", async () => {
    assert.ok(report.sweep.every((p) => p.single && p.single[0].every(Number.isFinite)));
    await until(page, () => document.querySelectorAll("#res-sweep .chart .chart-body canvas").length === 20);
    const labels = await page.$$eval("#res-sweep .chart", (figs) => figs.map((f) => [...f.querySelectorAll(".u-legend .u-label")].map((l) => l.textContent)));
    for (const l of labels) assert.ok(l.some((x) => x === "optimum for gobi at 50 km/h alone"), JSON.stringify(l));
    for (const c of (await chartInk(page)).filter((c) => /^(paved|gobi|rough|gravel): PI/.test(c.title))) assert.ok(c.drawn && c.ink > 50, JSON.stringify(c));
  });

  await t.test("a duty study's progress moves and cancel stops every worker", async () => {
    await setBudget(page, { particles: 10, iterations: 40, sweep: true });
    await page.click("#run-study");
    await until(page, () => window.trackride.runStatus() === "running" && [...document.querySelectorAll("#progress-table progress")].some((p) => p.value > 0 && p.value < p.max));
    await atPhase(page, "fused", "cancel");
    await waitEnded(page);
    assert.equal(await page.evaluate(() => window.trackride.runStatus()), "cancelled");
    assert.equal(await page.evaluate(() => window.trackride.workerCount()), 0);
    const cancelled = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(cancelled.cancelled, true);
    assert.equal(cancelled.singles.filter(Boolean).length, 5, "the single-index searches finished and are kept");
    // The per-condition part comes from the last stage, which a cancelled study never reaches.
    assert.deepEqual(cancelled.duty.conditions, []);
    assert.equal(await page.$$eval("#duty-results", (t) => t.length), 0);
  });

  await t.test("a whole-set-up link restores the duty table in a fresh browser", async () => {
    const setup = await page.evaluate(() => window.trackride.getSetup());
    await page.click("#copy-setup-link");
    await until(page, () => document.getElementById("link-out").value !== "");
    const link = new URL(await page.inputValue("#link-out"));
    const receiver = await openPage(t, link.pathname + link.hash);
    await pageReady(receiver.page);
    assert.deepEqual(await receiver.page.evaluate(() => window.trackride.getSetup()), setup);
    assert.equal(await receiver.page.isChecked("#f-duty_on"), true);
    assert.equal(await receiver.page.$$eval("#duty-table tbody tr", (rows) => rows.length), 2);
    assert.equal(await receiver.page.inputValue("#f-duty-conditions-0-road"), "gobi");
    assert.equal(await receiver.page.inputValue("#f-duty-conditions-1-road"), "iso-c");
    assert.equal(await receiver.page.inputValue("#f-duty-conditions-1-speed_kmh"), "40");
    assert.equal(await receiver.page.inputValue("#f-duty-conditions-0-share"), "3");
    await until(receiver.page, () => document.querySelector('[data-duty-share="1"]').textContent === "90.9 %");
    assertNoErrors(receiver.errors);
  });

  assertNoErrors(errors);
});

// The page runs the paper's study on its worker pool and gets the native CLI's report, bit for
// bit; it draws Table 3 with the same numbers, draws every chart, and logs no errors.
import assert from "node:assert/strict";
import { test } from "node:test";
import { table3Rows, table3Tsv } from "../../www/format.js";
import { assertNoErrors, openPage } from "./browser.mjs";
import { chartInk, cliStudy, pageReady, runStudy, setBudget, shownTable3, nextFrames, until } from "./helpers.mjs";

const FLAGS = ["--particles", "10", "--iterations", "12", "--seed", "1", "--sweep"];

test("a small study in the page equals `trackride study --json` and draws every result", async (t) => {
  // Tall enough that every result section is in view, so a layout shift anywhere would count.
  const { page, errors, context } = await openPage(t, "/", { contextOptions: { viewport: { width: 1280, height: 10_000 } } });
  await context.grantPermissions(["clipboard-read", "clipboard-write"]);
  // The CLI runs while the page loads and studies: they share the two cores, not the result.
  const cli = cliStudy(FLAGS);
  await pageReady(page);
  await setBudget(page, { particles: 10, iterations: 12, sweep: true });
  await page.evaluate(() => {
    window.__shift = 0;
    new PerformanceObserver((list) => {
      for (const e of list.getEntries()) if (!e.hadRecentInput) window.__shift += e.value;
    }).observe({ type: "layout-shift" });
  });
  assert.equal(await runStudy(page), "done");
  await page.waitForSelector("#table3 td.best");
  const expected = await cli;

  await t.test("the report is the CLI's report", async () => {
    const json = await page.evaluate(() => window.trackride.lastReportJson());
    const report = JSON.parse(json);
    assert.equal(report.complete, true);
    assert.equal(report.sweep.length, 28);
    assert.deepEqual(report, expected);
  });

  await t.test("Table 3 shows the CLI's numbers, best cells highlighted", async () => {
    const shown = await shownTable3(page);
    const want = table3Rows(expected.table3);
    assert.equal(shown.length, 5);
    shown.forEach((row, j) => {
      assert.deepEqual(row.cells, want[j].cells, `row ${j + 1}`);
      assert.equal(row.best, want[j].best, `best cell of row ${j + 1}`);
    });
  });

  await t.test("Copy puts Table 3 on the clipboard as TSV", async () => {
    await page.click("#copy-table3");
    await until(page, () => document.getElementById("copy-status").textContent !== "");
    const text = await page.evaluate(() => navigator.clipboard.readText());
    assert.equal(text, table3Tsv(expected.table3));
    assert.equal(text.split("\n")[1].split("\t").length, 9);
  });

  await t.test("every chart drew its series", async () => {
    // Results draw one chart per task after the study ends; wait for the last ones. Charts
    // drawn on request (the obstacle response) are not the study's.
    const STUDY_CHARTS = ".chart:not([data-on-demand])";
    await until(page, (sel) => document.querySelectorAll(`${sel} .chart-body canvas`).length === document.querySelectorAll(sel).length, STUDY_CHARTS);
    const charts = await chartInk(page, STUDY_CHARTS);
    // ks, cs, convergence, the restarts of each of the 7 searches, Figure 14 a–e, road, PSD,
    // and 4 roads × 5 indexes of the sweep.
    assert.equal(charts.length, 2 + 1 + 7 + 5 + 1 + 1 + 20);
    for (const c of charts) {
      assert.ok(c.drawn, `${c.title}: no canvas`);
      assert.ok(c.ink > 200, `${c.title}: only ${c.ink} coloured pixels of ${c.width}×${c.height}`);
    }
  });

  await t.test("nothing moved while the results streamed in", async () => {
    await nextFrames(page);
    const shift = await page.evaluate(() => window.__shift);
    assert.ok(shift < 0.01, `cumulative layout shift ${shift}`);
  });

  await t.test("dragging across one response chart zooms them all; double-click resets", async () => {
    // Each chart publishes the x range it shows (`data-x-range`); the zoom is a range, not pixels.
    const range = (n) => page.$eval(`#res-resp .chart:nth-child(${n})`, (f) => f.dataset.xRange.split(" ").map(Number));
    const full = await range(2);
    const overlay = page.locator("#res-resp .chart:nth-child(1) .u-over");
    await overlay.scrollIntoViewIfNeeded();
    const over = await overlay.boundingBox();
    const y = over.y + over.height / 2;
    await page.mouse.move(over.x + over.width * 0.3, y);
    await page.mouse.down();
    await page.mouse.move(over.x + over.width * 0.5, y, { steps: 5 });
    await page.mouse.up();
    await until(page, ([full]) => [2, 3, 4, 5, 6].every((n) => document.querySelector(`#res-resp .chart:nth-child(${n})`).dataset.xRange !== `${full[0]} ${full[1]}`), [full]);
    const [lo, hi] = await range(2);
    // 30 % to 50 % of the plot's width: a fifth of the window, inside it, on every chart alike.
    assert.ok(lo > full[0] && hi < full[1], `zoomed to ${lo}…${hi} within ${full}`);
    assert.ok(Math.abs((hi - lo) / (full[1] - full[0]) - 0.2) < 0.02, `zoomed to ${lo}…${hi} of ${full}`);
    for (const n of [1, 3, 4, 5, 6]) assert.deepEqual(await range(n), [lo, hi], `chart ${n}`);
    await page.mouse.dblclick(over.x + over.width * 0.4, y);
    // Figure 14 a–e share one time vector, so each is back on the same full range.
    await until(page, ([full]) => [1, 2, 3, 4, 5].every((n) => document.querySelector(`#res-resp .chart:nth-child(${n})`).dataset.xRange === `${full[0]} ${full[1]}`), [full]);
  });

  await t.test("a chart downloads as PNG", async () => {
    const [download] = await Promise.all([page.waitForEvent("download"), page.click("#res-conv .png")]);
    assert.equal(download.suggestedFilename(), "trackride-convergence.png");
    const file = await download.path();
    const { readFileSync } = await import("node:fs");
    assert.deepEqual([...readFileSync(file).subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
  });

  await t.test("the shown e0, allocation and modes come from the report", async () => {
    const e0 = await page.$$eval("#e0-table tbody tr td:nth-child(2)", (tds) => tds.map((td) => td.textContent));
    assert.equal(e0.length, 5);
    for (const v of e0) assert.notEqual(v, "–");
    const ks1 = await page.$eval("#alloc-table tbody tr td:nth-child(5)", (td) => td.textContent);
    assert.equal(Number(ks1), Number((expected.equal.ks[0] / 1e3).toPrecision(4)));
    const modeRows = await page.$$eval("#modes-table tbody tr", (trs) => trs.length);
    assert.equal(modeRows, expected.modes.baseline.length);
  });

  assertNoErrors(errors);
});

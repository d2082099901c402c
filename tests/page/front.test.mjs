// The trade-off front on the page: compute a small front of a cheap set-up in the workers;
// it is non-dominated and its hover readout and allocation table carry the core's numbers;
// "Use this design" sends the point to the quick check, which rates it to the same indexes;
// the CSV download is the core's; a whole-set-up link opened in a fresh browser carries the
// front's settings and recomputes the same front, number for number.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { download, pageReady, setBudget, until } from "./helpers.mjs";

/** Parses the numbers (with signs and exponents) out of a text. */
const numbers = (text) => (text.replace(/−/g, "-").match(/-?\d+(\.\d+)?([eE][+-]?\d+)?/g) ?? []).map(Number);
const close = (a, b, rel = 2e-3) => Math.abs(a - b) <= rel * Math.max(Math.abs(a), Math.abs(b), 1e-12);

/** Clicks Compute and waits for the front to end; returns its state. */
async function computeFront(page) {
  const before = await page.evaluate(() => window.trackride.front().runs);
  await page.click("#front-run");
  await until(page, (n) => {
    const f = window.trackride.front();
    return f.runs > n && ["done", "cancelled", "failed"].includes(f.status) && f.report;
  }, before);
  return page.evaluate(() => {
    const { at, ...rest } = window.trackride.front();
    return rest;
  });
}

test("trade-off front: compute, hover, pick, use, export, and the same front from a link", async (t) => {
  const viewport = { width: 1280, height: 7000 };
  const sharer = await openPage(t, "/", { contextOptions: { viewport } });
  await sharer.context.grantPermissions(["clipboard-read", "clipboard-write"]);
  const { page } = sharer;
  await pageReady(page);
  // A cheap set-up: few harmonics, a short window, a small swarm.
  await page.evaluate(() => {
    const s = window.trackride.getSetup();
    s.conditions.road.harmonics = 16;
    s.conditions.min_window_s = 4;
    window.trackride.setSetup(s);
  });
  await setBudget(page, { particles: 6, iterations: 6 });
  await page.fill("#front-points", "20");
  await until(page, () => window.trackride.getSetup().front?.points === 20);
  assert.equal(await page.inputValue("#front-x"), "1");
  assert.equal(await page.inputValue("#front-y"), "5");

  // Bad input names the field and computes nothing.
  await page.fill("#front-points", "60");
  await until(page, () => !document.getElementById("front-problem").hidden);
  assert.match(await page.textContent("#front-problem"), /20 to 50/);
  assert.equal(await page.isDisabled("#front-run"), true);
  await page.fill("#front-points", "20");
  await until(page, () => document.getElementById("front-problem").hidden && !document.getElementById("front-run").disabled);

  const first = await computeFront(page);
  assert.equal(first.status, "done", JSON.stringify(first.error));
  const r = first.report;
  assert.equal(r.complete, true);
  assert.deepEqual([r.x_pi, r.y_pi], [1, 5]);
  assert.ok(r.points.length >= 5 && r.points.length <= 20, `${r.points.length} points`);
  // Non-dominated in (PI1, PI5), x ascending; every point feasible; the front improves on the baseline.
  for (let i = 0; i < r.points.length; i++) {
    const p = r.points[i];
    assert.ok(p.violation <= 0);
    if (i > 0) assert.ok(p.pi[0] > r.points[i - 1].pi[0] && p.pi[4] < r.points[i - 1].pi[4], `point ${i + 1}`);
  }
  assert.deepEqual(r.reference, [r.baseline_pi[0], r.baseline_pi[4]]);
  // The hypervolume, recomputed here: the staircase of the points inside the reference box.
  const inside = r.points.filter((p) => p.pi[0] < r.reference[0] && p.pi[4] < r.reference[1]);
  const area = inside.reduce((a, p, i) => a + ((inside[i + 1]?.pi[0] ?? r.reference[0]) - p.pi[0]) * (r.reference[1] - p.pi[4]), 0);
  assert.ok(Math.abs(area - r.hypervolume) <= 1e-12 * Math.max(area, 1), `hypervolume ${r.hypervolume} vs ${area}`);
  assert.equal(r.hypervolume > 0, inside.length > 0);
  assert.match(await page.textContent("#front-summary"), /Hypervolume against the baseline/);

  await t.test("hovering a point shows its indexes, clicking it shows its allocation", async () => {
    const k = Math.floor(r.points.length / 2);
    const p = r.points[k];
    const at = await page.evaluate((k) => window.trackride.front().at(k), k);
    await page.mouse.move(at.x, at.y);
    await until(page, (k) => document.getElementById("front-hover").textContent.startsWith(`Point ${k + 1} of`), k);
    const shown = numbers(await page.textContent("#front-hover"));
    // "Point k of N: PI1 v …, PI2 v …": after k and N, each index's number then its value.
    const values = [3, 5, 7, 9, 11].map((i) => shown[i]);
    values.forEach((v, j) => assert.ok(close(v, p.pi[j]), `PI${j + 1}: shown ${v}, core ${p.pi[j]}`));
    await page.mouse.click(at.x, at.y);
    await until(page, (k) => window.trackride.front().picked === k, k);
    const rows = await page.$$eval("#front-alloc-table tbody tr", (trs) => trs.map((tr) => [...tr.querySelectorAll("td.num")].map((td) => td.textContent)));
    assert.equal(rows.length, 12);
    rows.forEach((cells, i) => {
      // lz, ks baseline, ks point, cs baseline, cs point (kN/m, kN s/m).
      assert.ok(close(Number(cells[2]), p.ks[i] / 1e3), `ks of wheel ${i + 1}: ${cells[2]} vs ${p.ks[i]}`);
      assert.ok(close(Number(cells[4]), p.cs[i] / 1e3), `cs of wheel ${i + 1}: ${cells[4]} vs ${p.cs[i]}`);
    });
    assert.equal(await page.inputValue("#front-pick"), String(k));
  });

  await t.test("“Use this design” sends the point to the quick check", async () => {
    const k = await page.evaluate(() => window.trackride.front().picked);
    const p = r.points[k];
    await page.click("#front-use");
    await until(page, (k) => new RegExp(`^point ${k + 1} of the PI1–PI5 front, steady state`).test(document.getElementById("quick-status").textContent), k);
    assert.equal(await page.inputValue("#quick-alloc"), "design");
    const pis = await page.$$eval("#quick-table tbody tr", (trs) => trs.slice(0, 5).map((tr) => tr.querySelector("td.num").textContent));
    pis.forEach((v, j) => assert.ok(close(Number(v), p.pi[j]), `PI${j + 1}: quick check ${v}, front ${p.pi[j]}`));
  });

  await t.test("the CSV download is the core's front CSV", async () => {
    const file = await download(page, () => page.click("#front-csv"));
    assert.equal(file.name, "trackride-front-PI1-PI5.csv");
    assert.equal(file.text, first.csv);
    const lines = file.text.trimEnd().split("\r\n");
    assert.equal(lines.length, r.points.length + 1);
    assert.match(lines[0], /^point,PI1 \(m\/s\^2\),PI2 \(m\)/);
    const row = lines[1].split(",").map(Number);
    assert.equal(row[1], r.points[0].pi[0]);
    assert.equal(row[7], r.points[0].ks[0]);
  });

  await t.test("a whole-set-up link gives the same front in a fresh browser", async () => {
    await page.click("#copy-setup-link");
    await until(page, () => /Copied the whole-set-up link/.test(document.getElementById("link-status").textContent));
    const link = await page.inputValue("#link-out");
    const setup = await page.evaluate(() => window.trackride.getSetup());
    assert.deepEqual(setup.front, { x_pi: 1, y_pi: 5, points: 20, sweep_iterations: 60, sweep_stall_iterations: 20 });
    const receiver = await openPage(t, new URL(link).pathname + new URL(link).hash, { contextOptions: { viewport } });
    await pageReady(receiver.page);
    assert.deepEqual(await receiver.page.evaluate(() => window.trackride.getSetup()), setup);
    assert.equal(await receiver.page.inputValue("#front-points"), "20");
    const again = await computeFront(receiver.page);
    assert.equal(again.status, "done", JSON.stringify(again.error));
    assert.equal(again.report.points.length, r.points.length);
    again.report.points.forEach((p, i) => {
      assert.deepEqual(p.pi, r.points[i].pi, `point ${i + 1}: indexes`);
      assert.deepEqual(p.ks, r.points[i].ks, `point ${i + 1}: ks`);
      assert.deepEqual(p.cs, r.points[i].cs, `point ${i + 1}: cs`);
    });
    assert.equal(again.report.hypervolume, r.hypervolume);
    assert.equal(again.csv, first.csv);
    assertNoErrors(receiver.errors);
  });

  assertNoErrors(sharer.errors);
});

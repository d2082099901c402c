// Ride metrics on the page: the quick check shows a_w with its ISO 2631-1 comfort band and
// the absorbed power; after a study the ride-limited speed table (baseline, equal, expert on
// the four GJB roads) appears, computed in a worker; a study can add a_w as an index and hold
// absorbed power to a limit; the obstacle chart draws pixels.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { chartInk, pageReady, runStudy, setBudget, until } from "./helpers.mjs";

test("ride metrics: quick check, ride-limit table and obstacle chart", async (t) => {
  const { page, errors } = await openPage(t, "/", { contextOptions: { viewport: { width: 1280, height: 6000 } } });
  await pageReady(page);

  await t.test("the quick check shows a_w and its comfort band", async () => {
    await page.click("#quick-run");
    await until(page, () => document.querySelector("#quick-aw td.num")?.textContent.trim() !== "–");
    const aw = Number((await page.textContent("#quick-aw td.num")).replace(/[^0-9.eE+-]/g, ""));
    const band = (await page.textContent("#quick-band td.num")).trim();
    const power = Number((await page.textContent("#quick-power td.num")).replace(/[^0-9.eE+-]/g, ""));
    // The calibrated Gobi preset at 50 km/h: the baseline's a_w is 1.54 m/s² (docs/MODEL.md §10),
    // inside the overlapping "uncomfortable" (0.8–1.6) and "very uncomfortable" (1.25–2.5) bands.
    assert.ok(Math.abs(aw - 1.54) < 0.01, `a_w ${aw}`);
    assert.match(band, /uncomfortable/i);
    assert.match(band, /very/i);
    assert.ok(power > 0 && power < 6, `absorbed power ${power}`);
  });

  await t.test("the ride-limit table appears after a study", async () => {
    await setBudget(page, { particles: 4, iterations: 3 });
    assert.equal(await runStudy(page), "done");
    await until(page, () => document.querySelectorAll("#ride-limit-table tbody tr").length === 4);
    const cells = await page.$$eval("#ride-limit-table tbody td", (tds) => tds.map((td) => td.textContent.trim()));
    assert.equal(cells.length, 12);
    for (const c of cells) assert.match(c, /^(\d+\.\d|> 100|≤ 5)$/, c);
  });

  await t.test("a study with a_w as an extra index and an absorbed-power limit meets the limit", async () => {
    const basePower = Number((await page.textContent("#quick-power td.num")).replace(/[^0-9.eE+-]/g, ""));
    const limit = Number((0.9 * basePower).toPrecision(3));
    await page.check("#f-extra-use_aw");
    await page.check("#f-constraints-limit_power");
    await page.fill("#f-constraints-ride_limits-0-max", String(limit));
    await until(
      page,
      (w) => {
        const s = window.trackride.getSetup();
        return s.version === 2 && s.extra.indexes.join() === "aw" && s.constraints.ride_limits[0]?.max === w && !document.getElementById("run-study").disabled;
      },
      limit,
    );
    assert.equal(await runStudy(page), "done");
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.deepEqual(report.extra_indexes, ["aw"]);
    for (const o of [report.equal, report.expert]) {
      assert.equal(o.violation, 0, `${o.name} infeasible`);
      assert.ok(o.ride.absorbed_power_w <= limit, `${o.name}: ${o.ride.absorbed_power_w} W > ${limit} W`);
    }
    // Table 3 gains the a_w row after the five, and e0 lists the a_w search, with the report's values.
    await until(page, () => document.querySelectorAll("#table3 tbody tr").length === 6);
    const last = await page.$$eval("#table3 tbody tr:last-child td .num", (tds) => tds.map((td) => td.textContent));
    assert.equal(Number(last[1]), Number(report.table3.extra[0].equal.toPrecision(4)));
    const e0 = await page.$eval('#e0-table tr[data-extra="aw"] td', (td) => td.textContent);
    assert.equal(Number(e0), Number(report.e0_extra[0].toPrecision(4)));
    // The a_w search has a certificate row of its own, after the five and before the fused two.
    await until(page, () => document.querySelectorAll("#cert-table tbody tr").length === 8);
    const runs = await page.$$eval("#cert-table tbody tr", (trs) => trs.map((tr) => tr.dataset.run));
    assert.deepEqual(runs, ["PI1", "PI2", "PI3", "PI4", "PI5", "aw", "equal", "expert"]);
    const c = report.extra_singles[0].certificate;
    const restarts = await page.$eval('#cert-table tr[data-run="aw"] td[data-cert="restarts"]', (td) => td.textContent);
    assert.equal(Number(restarts), c.restarts);
    const best = await page.$eval('#cert-table tr[data-run="aw"] td[data-cert="best"]', (td) => td.textContent);
    assert.equal(Number(best), Number(c.best.toPrecision(4)));
  });

  await t.test("the obstacle chart has pixels", async () => {
    await page.click("#shock-run");
    await until(page, () => /peak/.test(document.getElementById("shock-status").textContent));
    const ink = (await chartInk(page)).find((c) => c.title.startsWith("Driver vertical acceleration over the obstacle"));
    assert.ok(ink?.drawn && ink.ink > 50, JSON.stringify(ink));
    assert.match(await page.textContent("#shock-status"), /lift-off|No wheel leaves/i);
  });

  assertNoErrors(errors);
});

// Results first: when a study ends, its summary (the recommended allocation with an equal /
// expert toggle, that allocation's Table 3 column, the certificate of its search and a
// copy-link button) fills one 1280×800 screen without the user scrolling. Every search's
// certificate on the page equals the report's, and the warning shows exactly when a search's
// restarts ended more than 0.5 % apart (or one ended infeasible). The convergence figure draws
// each search's restarts. The link copied from the summary reopens the study's set-up. "Search
// again, longer" continues the study from its optima, or, when the swarm has fewer particles
// than the study has optima, searches afresh and says so in a notice.
import assert from "node:assert/strict";
import { test } from "node:test";
import { fmt, fmtFixed, table3Rows } from "../../www/format.js";
import { assertNoErrors, openPage } from "./browser.mjs";
import { chartInk, pageReady, runStudy, setBudget, until } from "./helpers.mjs";

const RUNS = ["PI1", "PI2", "PI3", "PI4", "PI5", "equal", "expert"];

/** The part of the element's box outside the window (0 when it is wholly on screen). */
function offScreen(page, selector) {
  return page.$eval(selector, (el) => {
    const r = el.getBoundingClientRect();
    const w = document.documentElement.clientWidth;
    const hgt = window.innerHeight;
    return Math.max(0, -r.top) + Math.max(0, r.bottom - hgt) + Math.max(0, -r.left) + Math.max(0, r.right - w) + (r.width === 0 || r.height === 0 ? 1 : 0);
  });
}

test("results first: the summary fits one 1280×800 screen, and every certificate is the report's", async (t) => {
  const { page, errors, context } = await openPage(t, "/", { contextOptions: { viewport: { width: 1280, height: 800 } } });
  await context.grantPermissions(["clipboard-read", "clipboard-write"]);
  await pageReady(page);
  // At this budget (seed 1) some searches' restarts agree within 0.5 % and some do not, a few
  // on either side of the line: both sides of the warning rule are exercised.
  await setBudget(page, { particles: 16, iterations: 40 });
  assert.equal(await runStudy(page), "done");
  const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
  assert.equal(report.complete, true);
  const optima = [...report.singles, report.equal, report.expert];

  await t.test("the summary is on screen when the study ends, the user having scrolled nowhere", async () => {
    for (const sel of ["#res-top-h", ".segmented", "#copy-result-link", "#rec-alloc", "#rec-table3", "#rec-cert"]) {
      assert.equal(await offScreen(page, sel), 0, `${sel} is not wholly on screen`);
    }
    assert.equal(await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth), 0, "the page scrolls sideways");
  });

  await t.test("the toggle picks the recommended allocation: its ks, cs, Table 3 column and certificate", async () => {
    const rows = table3Rows(report.table3);
    for (const [k, first] of [
      ["expert", 4],
      ["equal", 1],
    ]) {
      await page.click(`label[for="rec-${k}"]`);
      await until(page, (k) => document.querySelector("#rec-table3 thead th:nth-child(3)").textContent === k, k);
      const t3 = await page.$$eval("#rec-table3 tbody tr", (trs) => trs.map((tr) => [...tr.querySelectorAll("td.num")].map((td) => td.textContent)));
      assert.deepEqual(
        t3,
        rows.map((r) => [r.cells[0], r.cells[first], r.cells[first + 1], r.cells[first + 2]]),
        `${k}: Table 3 column`,
      );
      const alloc = await page.$$eval("#rec-alloc tbody tr", (trs) => trs.map((tr) => [...tr.querySelectorAll("td.num")].map((td) => td.textContent)));
      assert.deepEqual(
        alloc,
        report[k].ks.map((ks, i) => [fmt(ks / 1e3), fmt(report.baseline.ks[i] / 1e3), fmt(report[k].cs[i] / 1e3), fmt(report.baseline.cs[i] / 1e3)]),
        `${k}: allocation`,
      );
      const c = report[k].certificate;
      assert.equal(await page.textContent('#rec-cert [data-cert="spread"]'), `${fmtFixed(c.spread_percent, 3)} %`);
      assert.equal(await page.textContent('#rec-cert [data-cert="restarts"]'), String(c.restarts));
      assert.equal(await page.isVisible("#rec-cert .cert-warning"), !c.agrees, `${k}: summary warning`);
      assert.equal(await offScreen(page, "#res-top"), 0, `${k}: the summary still fits the screen`);
    }
  });

  await t.test("the certificate table is the report's certificates, warned exactly above 0.5 %", async () => {
    const shown = await page.$$eval("#cert-table tbody tr", (trs) =>
      trs.map((tr) => ({
        run: tr.dataset.run,
        cells: Object.fromEntries([...tr.querySelectorAll("td[data-cert]")].map((td) => [td.dataset.cert, td.textContent])),
        warned: tr.querySelector('[data-cert="verdict"] .cert-warning') !== null,
      })),
    );
    assert.deepEqual(
      shown.map((s) => s.run),
      RUNS,
    );
    let warned = 0;
    optima.forEach((o, r) => {
      const c = o.certificate;
      const s = shown[r].cells;
      assert.equal(s.value, fmt(o.value), `${RUNS[r]} value`);
      assert.equal(s.restarts, String(c.restarts), `${RUNS[r]} restarts`);
      assert.equal(c.restart_values.length, c.restarts);
      assert.equal(s.best, fmt(c.best), `${RUNS[r]} best`);
      assert.equal(s.worst, fmt(c.worst), `${RUNS[r]} worst`);
      if (c.restart_feasible.every(Boolean)) {
        assert.equal(c.best, Math.min(...c.restart_values), `${RUNS[r]}: best is the lowest restart`);
        assert.equal(c.worst, Math.max(...c.restart_values), `${RUNS[r]}: worst is the highest restart`);
      }
      const spread = (100 * (c.worst - c.best)) / Math.abs(c.best);
      assert.ok(Math.abs(spread - c.spread_percent) <= 1e-9 * Math.max(1, spread), `${RUNS[r]}: spread ${c.spread_percent} is not (worst − best)/best`);
      assert.equal(s.spread, `${fmtFixed(c.spread_percent, 3)} %`, `${RUNS[r]} spread`);
      assert.equal(s["search-evaluations"], String(c.search_evaluations), `${RUNS[r]} swarm evaluations`);
      assert.equal(s["polish-evaluations"], String(c.polish_evaluations), `${RUNS[r]} polish evaluations`);
      assert.ok(c.search_evaluations + c.polish_evaluations <= o.evaluations, `${RUNS[r]}: the certificate counts more evaluations than the search used`);
      const gain = c.polish_evaluations === 0 ? "no polish" : c.polish_improved ? `improved −${fmtFixed(c.polish_gain_percent, 3)} %` : "no gain";
      const continued = c.continued_from == null ? "" : `, continued with the budget left from ${fmtFixed(c.continued_from, 5)}`;
      assert.equal(s.polish, gain + continued, `${RUNS[r]} polish`);
      // Only a fused optimum is continued, and a continuation never makes it worse.
      if (c.continued_from != null) {
        assert.ok(RUNS[r] === "equal" || RUNS[r] === "expert", `${RUNS[r]}: a single-index search was continued`);
        assert.ok(c.best <= c.continued_from, `${RUNS[r]}: the continuation made it worse`);
      }
      assert.equal(c.polish_improved, c.best < c.swarm_best, `${RUNS[r]}: polish_improved`);
      const shouldWarn = c.spread_percent > 0.5 || c.restart_feasible.some((f) => !f);
      assert.equal(c.agrees, !shouldWarn, `${RUNS[r]}: the report's verdict`);
      assert.equal(shown[r].warned, shouldWarn, `${RUNS[r]}: spread ${c.spread_percent} %, warning shown: ${shown[r].warned}`);
      if (shouldWarn) warned += 1;
    });
    t.diagnostic(`spreads: ${optima.map((o, r) => `${RUNS[r]} ${o.certificate.spread_percent.toFixed(3)} %`).join(", ")}`);
    assert.ok(warned > 0 && warned < optima.length, `${warned} of 7 searches warned: the budget no longer exercises both sides of the rule`);
    // The e0 table flags the same single-index searches, and the summary's banner counts them all.
    const e0Flags = await page.$$eval("#e0-table tbody tr", (trs) => trs.map((tr) => tr.querySelector(".cert-flag") !== null));
    assert.deepEqual(
      e0Flags,
      report.singles.map((o) => !o.certificate.agrees),
    );
    assert.equal(await page.isVisible("#cert-banner"), true);
    assert.equal(await page.$eval("#cert-banner", (el) => el.classList.contains("bad")), true);
    assert.match(await page.textContent("#cert-banner"), new RegExp(`^⚠ ${warned} of the searches may have missed their optimum, their restarts ending more than 0\\.5 % apart`));
    // Table 3's certificate lines: one per fused search, warned as the table is.
    const lines = await page.$$eval("#table3-cert .cert-line", (ps) => ps.map((p) => p.querySelector(".cert-warning") !== null));
    assert.deepEqual(lines, [!report.equal.certificate.agrees, !report.expert.certificate.agrees]);
  });

  await t.test("the convergence figure draws every search's restarts, one line each", async () => {
    await until(page, () => [...document.querySelectorAll("#res-conv .chart-body")].every((b) => b.querySelector("canvas")));
    const lines = await page.$$eval("#res-conv .chart-grid.restarts .chart", (figs) => figs.map((f) => f.querySelectorAll(".u-legend .u-series").length - 1));
    assert.deepEqual(
      lines,
      optima.map((o) => o.restart_histories.length),
    );
    for (const o of optima) assert.equal(o.restart_histories.length, o.certificate.restarts);
    const ink = (await chartInk(page)).filter((c) => /^Restarts|^Figure 13/.test(c.title));
    assert.equal(ink.length, 8);
    for (const c of ink) assert.ok(c.ink > 200, `${c.title}: only ${c.ink} coloured pixels`);
  });

  await t.test("the summary's link reopens the study's set-up", async () => {
    await page.click("#copy-result-link");
    await until(page, () => /^Copied a link/.test(document.getElementById("result-link-status").textContent));
    const link = await page.evaluate(() => navigator.clipboard.readText());
    assert.match(link, /#s=1\./);
    const other = await context.newPage();
    await other.goto(link);
    await pageReady(other);
    assert.deepEqual(await other.evaluate(() => window.trackride.getSetup()), report.setup);
    await other.close();
  });

  await t.test("a warning offers a search twice as long, which continues the study at ×2 from its optima", async () => {
    // This study warned (above), so the certificates offer the remedy.
    assert.equal(await page.textContent("#search-longer"), "Search again, ×2 longer");
    const before = await page.evaluate(() => window.trackride.runsStarted());
    await page.click("#search-longer");
    await until(page, (n) => window.trackride.runsStarted() > n && window.trackride.runStatus() === "done", before);
    assert.equal(await page.evaluate(() => window.trackride.getSetup().search?.length), 2);
    const longer = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(longer.setup.search.length, 2);
    assert.deepEqual({ ...longer.setup, search: undefined }, { ...report.setup, search: undefined });
    // The set-up was this study's, so the longer one started from its optima (each once, in
    // run order) and ended at or below every one of them: the single-index optima by value,
    // the fused ones rated under the longer study's e0 (U = sqrt(Σ w_j D_j²)).
    const starts = [];
    for (const o of optima) if (!starts.some((a) => JSON.stringify(a) === JSON.stringify({ ks_n_per_m: o.ks, cs_ns_per_m: o.cs }))) starts.push({ ks_n_per_m: o.ks, cs_ns_per_m: o.cs });
    assert.deepEqual(longer.setup.search.starts, starts);
    report.singles.forEach((o, j) => assert.ok(longer.singles[j].value <= o.value, `e0_${j + 1}: ${longer.singles[j].value} after ${o.value}`));
    const u = (w, pi) => Math.sqrt(pi.reduce((s, p, j) => s + w[j] * ((p - longer.e0[j]) / longer.e0[j]) ** 2, 0));
    for (const k of ["equal", "expert"]) {
      const before = u(longer[`weights_${k}`].w, report[k].pi);
      assert.ok(longer[k].value <= before * (1 + 1e-12), `${k}: U ${longer[k].value} after ${before}`);
    }
    // The certificates say which restart continued, the PSO panel shows the starts, and
    // they can be dropped from the set-up.
    assert.match(await page.textContent("#cert-continued"), new RegExp(`from that study's ${starts.length} optima`));
    assert.match(await page.textContent("#search-starts"), new RegExp(`from ${starts.length} allocations`));
    await page.click("#clear-starts");
    assert.equal(await page.evaluate(() => window.trackride.getSetup().search?.starts), undefined);
    assert.equal(await page.$("#search-starts"), null);
    // Every swarm ran up to twice the generations: the longer study spent more.
    const spent = (r) => [...r.singles, r.equal, r.expert].reduce((n, o) => n + o.evaluations, 0);
    assert.ok(spent(longer) > spent(report), `${spent(longer)} evaluations at ×2, ${spent(report)} at ×1`);
    // The offer follows the new report: ×4 while a search still warns, none when all agree.
    const warns = [...longer.singles, longer.equal, longer.expert].some((o) => !o.certificate.agrees);
    if (warns) assert.equal(await page.textContent("#search-longer"), "Search again, ×4 longer");
    else assert.equal(await page.$("#search-longer"), null);
  });

  assertNoErrors(errors);
});

test("a swarm too small to start from every optimum searches longer afresh, and the page says why", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  // Six particles take at most six starts; this study (seed 1) has seven distinct optima and
  // its certificates warn, so the remedy is on offer but cannot continue the study.
  await setBudget(page, { particles: 6, iterations: 30 });
  assert.equal(await runStudy(page), "done");
  const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
  const optima = new Set([...report.singles, report.equal, report.expert].map((o) => JSON.stringify([o.ks, o.cs]))).size;
  assert.equal(optima, 7);
  const before = await page.evaluate(() => window.trackride.runsStarted());
  await page.click("#search-longer");
  await until(page, (n) => window.trackride.runsStarted() > n && window.trackride.runStatus() === "done", before);
  const longer = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
  assert.equal(longer.setup.search.length, 2);
  assert.equal(longer.setup.search.starts, undefined);
  assert.match(await page.textContent("#notice-longer"), /starts afresh, so an optimum may come back worse than in the study it follows: that study has 7 optima and the swarm takes at most 6 starts/);
  assert.equal(await page.$("#cert-continued"), null);
  assertNoErrors(errors);
});

// The page from a 360 px phone to a 2560 px screen: on load the quick check already shows the
// baseline's indexes, static loads and modes (computed in a worker, the same numbers the study
// later reports for the baseline); after a short study nothing overflows sideways and the key
// parts are on the page. Each size saves screenshots (top of the page, the results summary and
// the whole page) into target/screenshots/, printed in the test output, for a person to look at.
import assert from "node:assert/strict";
import { mkdirSync } from "node:fs";
import path from "node:path";
import { test } from "node:test";
import { fmt, fmtFixed } from "../../www/format.js";
import { assertNoErrors, openPage, REPO_ROOT } from "./browser.mjs";
import { nextFrames, pageReady, runStudy, setBudget, until } from "./helpers.mjs";

const SHOTS = path.join(REPO_ROOT, "target", "screenshots");

const SIZES = [
  { name: "phone", width: 360, height: 800 },
  { name: "desktop", width: 1280, height: 800 },
  { name: "wide", width: 2560, height: 1440 },
];

/** Elements that must be on the page, rendered and inside its width. */
const KEY = ["#run-study", "#quick-table", "#quick-loads", "#quick-modes", "#res-top", "#rec-alloc", "#rec-table3", "#rec-cert", "#copy-result-link", "#cert-table", "#table3", "#e0-table", "#f-search-method"];

/** Every element that sticks out past the page's right edge, outside a scrolling box. */
function overflowing(page) {
  return page.evaluate(() => {
    const w = document.documentElement.clientWidth;
    const scrolls = (el) => {
      for (let p = el.parentElement; p; p = p.parentElement) {
        const s = getComputedStyle(p);
        if (/(auto|scroll|hidden)/.test(s.overflowX) && p !== document.documentElement && p !== document.body) return true;
      }
      return false;
    };
    return [...document.body.querySelectorAll("*")]
      .filter((el) => {
        const r = el.getBoundingClientRect();
        return r.width > 0 && (r.right > w + 0.5 || r.left < -0.5) && !scrolls(el) && !el.classList.contains("sr-only") && !el.closest(".sr-only, .skip-link");
      })
      .slice(0, 5)
      .map((el) => `${el.tagName.toLowerCase()}${el.id ? `#${el.id}` : ""}.${el.className}`);
  });
}

for (const size of SIZES) {
  test(`${size.width}×${size.height}: the quick check is filled on load, nothing overflows, the key parts show`, async (t) => {
    const { page, errors } = await openPage(t, "/", { contextOptions: { viewport: { width: size.width, height: size.height } } });
    await pageReady(page);
    mkdirSync(SHOTS, { recursive: true });
    const shot = async (what, opts = {}) => {
      const file = path.join(SHOTS, `${size.width}x${size.height}-${what}.png`);
      await page.screenshot({ path: file, ...opts });
      t.diagnostic(`screenshot: ${file}`);
    };

    // No empty dashes: nobody pressed Simulate, yet the baseline's numbers are there.
    await until(page, () => [...document.querySelectorAll("#quick-table td.num, #quick-loads td, #quick-modes td")].every((td) => td.textContent !== "–" && td.textContent !== ""));
    assert.match(await page.textContent("#quick-status"), /^baseline of the current set-up, steady state: \d+ ms in a worker/);
    const quick = await page.$$eval("#quick-table tbody tr td.num", (tds) => tds.map((td) => td.textContent));
    const loads = await page.$$eval("#quick-loads td", (tds) => tds.map((td) => td.textContent));
    const modes = await page.$$eval("#quick-modes tbody tr", (trs) => trs.map((tr) => [...tr.querySelectorAll("td")].map((td) => td.textContent)));
    assert.equal(loads.length, 12);
    assert.equal(modes.length, 6);
    await nextFrames(page);
    await shot("load");

    await setBudget(page, { particles: 6, iterations: 4 });
    assert.equal(await runStudy(page), "done");
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    await until(page, () => document.querySelectorAll(".chart:not([data-on-demand]) .chart-body canvas").length === document.querySelectorAll(".chart:not([data-on-demand])").length);
    await nextFrames(page);

    await t.test("the quick check on load showed the baseline the study reports", () => {
      // Two routes to the same numbers: the quick check's simulate() in a pool worker and the
      // study driver's baseline evaluation; the vehicle's weight is carried by its wheels.
      assert.deepEqual(
        quick.slice(0, 5),
        report.baseline.pi.map((x) => fmt(x)),
      );
      assert.deepEqual(
        modes,
        report.modes.baseline.slice(0, 6).map((m) => [m.label, fmtFixed(m.freq_hz, 3), fmtFixed(m.damping_ratio, 3)]),
      );
      const v = report.setup.vehicle;
      const weightKn = ((v.body_mass_kg + v.wheels.reduce((a, w) => a + w.mass_kg, 0)) * 9.81) / 1e3;
      const sumKn = loads.map(Number).reduce((a, b) => a + b, 0);
      assert.ok(Math.abs(sumKn - weightKn) / weightKn < 1e-3, `static loads sum to ${sumKn} kN, the vehicle weighs ${weightKn} kN`);
    });

    await t.test("nothing overflows sideways; the key parts are on the page", async () => {
      const over = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
      assert.ok(over <= 0, `the page is ${over} px wider than the ${size.width} px window: ${await overflowing(page)}`);
      assert.deepEqual(await overflowing(page), []);
      for (const sel of KEY) {
        // A wide table may scroll inside its own box on a phone; that box must fit the page.
        const box = await page.$eval(sel, (el) => {
          const r = (el.closest(".table-wrap") ?? el).getBoundingClientRect();
          const s = getComputedStyle(el);
          return { w: r.width, h: r.height, left: r.left, right: r.right, hidden: s.visibility === "hidden" || s.display === "none" };
        });
        assert.ok(box.w > 0 && box.h > 0 && !box.hidden, `${sel} is not rendered`);
        assert.ok(box.left >= -0.5 && box.right <= size.width + 0.5, `${sel} spans ${box.left}…${box.right} px of a ${size.width} px window`);
      }
      // The summary reads at a glance: its tables fit their boxes at every size, unscrolled.
      for (const sel of ["#rec-alloc", "#rec-table3"]) {
        const [w, box] = await page.$eval(sel, (el) => [el.scrollWidth, el.parentElement.clientWidth]);
        assert.ok(w <= box, `${sel} is ${w} px wide in a ${box} px box`);
      }
    });

    await shot("study-top");
    await page.$eval("#res-top", (el) => el.scrollIntoView({ block: "start" }));
    await nextFrames(page);
    await shot("results-top");
    await shot("full", { fullPage: true });
    assertNoErrors(errors);
  });
}

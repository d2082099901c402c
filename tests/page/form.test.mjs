// The set-up form: one object that round-trips the core's Setup schema, inline errors from
// the core next to the named input, the live expert mean and normalisation note, the quick
// simulate, the cost line, and a layout that holds from 1280 px down to a tablet.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage } from "./browser.mjs";
import { nextFrames, pageReady, runStudy, until } from "./helpers.mjs";

test("the set-up form", async (t) => {
  const { page, errors } = await openPage(t, "/");
  await pageReady(page);
  const defaults = await page.evaluate(() => window.trackride.getSetup());

  await t.test("getSetup/setSetup round-trip a full Setup exactly", async () => {
    assert.equal(defaults.version, 1);
    assert.equal(defaults.vehicle.wheels.length, 12);
    assert.equal(defaults.weights.custom, null);
    assert.equal(defaults.constraints.travel_limit_m, null);
    const edited = structuredClone(defaults);
    edited.conditions.road.spectrum = { kind: "power_law", g0_m3: 1e-4, n0_cycles_per_m: 0.1, waviness: 2.5 };
    edited.conditions.speed_kmh = 35.5;
    edited.conditions.seed = 4294967295;
    edited.weights.custom = [0.5, 0.1, 0.1, 0.2, 0.1];
    edited.weights.expert_table.push([0.1, 0.2, 0.3, 0.2, 0.2]);
    edited.constraints.travel_limit_m = 0.12;
    edited.design.mode = "free";
    edited.vehicle.wheels.push({ ...edited.vehicle.wheels[11], lz_m: -2.5 });
    edited.study.sweep_speeds_kmh = [15, 45];
    await page.evaluate((s) => window.trackride.setSetup(s), edited);
    assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), edited);
    // The inputs show the values they now hold.
    assert.equal(await page.inputValue("#f-conditions-speed_kmh"), "35.5");
    assert.equal(await page.inputValue("#f-conditions-road-spectrum-waviness"), "2.5");
    assert.equal(await page.inputValue("#f-constraints-travel_limit_m"), "0.12");
    assert.equal(await page.inputValue("#f-study-sweep_speeds_kmh"), "15, 45");
    assert.equal(await page.$$eval("table.wheels tbody tr", (r) => r.length), 13);
    // A partial object takes the defaults for what it leaves out.
    await page.evaluate(() => window.trackride.setSetup({ conditions: { speed_kmh: 20 } }));
    const partial = await page.evaluate(() => window.trackride.getSetup());
    assert.deepEqual(partial, { ...defaults, conditions: { ...defaults.conditions, speed_kmh: 20 } });
    await page.click("#reset-setup");
    assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);
  });

  await t.test("an invalid input shows the core's message beside it and blocks Run", async () => {
    const input = "#f-vehicle-wheels-2-mass_kg"; // wheel 3
    await page.fill(input, "-5");
    await until(page, (sel) => document.querySelector(sel).getAttribute("aria-invalid") === "true", input);
    const err = await page.textContent(`${input}-err`);
    assert.match(err, /must be a number from 10 to 2000 kg, got -5/);
    assert.match(await page.textContent("#setup-problem"), /vehicle\.wheels\[3\]\.mass_kg/);
    assert.equal(await page.isDisabled("#run-study"), true);
    // A whole-number field refuses a fraction before the core sees it.
    await page.fill("#f-pso-particles", "12.5");
    await until(page, () => !document.getElementById("f-pso-particles-err").hidden);
    await page.fill("#f-pso-particles", "40");
    await page.fill(input, "332");
    await until(page, () => !document.getElementById("run-study").disabled);
    assert.equal(await page.getAttribute(input, "aria-invalid"), null);
    assert.equal(await page.isHidden("#setup-problem"), true);
    // Labels name every input (so it is reachable and announced by name).
    const unlabelled = await page.$$eval("#setup-form input, #setup-form select", (els) => els.filter((e) => !document.querySelector(`label[for="${e.id}"]`)).map((e) => e.id));
    assert.deepEqual(unlabelled, []);
  });

  await t.test("the expert table keeps a live mean row and the normalisation note", async () => {
    const mean = () => page.$$eval("table.experts tfoot td.num", (tds) => tds.map((td) => td.textContent));
    assert.deepEqual(await mean(), ["0.310", "0.142", "0.154", "0.334", "0.060"]);
    await page.click("text=Add expert");
    await page.fill("#f-weights-expert_table-5-0", "1");
    await page.fill("#f-weights-expert_table-5-1", "0");
    await page.fill("#f-weights-expert_table-5-2", "0");
    await page.fill("#f-weights-expert_table-5-3", "0");
    await page.fill("#f-weights-expert_table-5-4", "0");
    // The row updates after each input's validation: wait for the last of the five.
    await until(page, () => [...document.querySelectorAll("table.experts tfoot td.num")].map((td) => td.textContent).join() === "0.425,0.118,0.128,0.278,0.050");
    assert.deepEqual(await mean(), ["0.425", "0.118", "0.128", "0.278", "0.050"]);
    await page.click('[aria-label="Remove expert 6"]');
    await until(page, () => document.querySelector("table.experts tfoot td.num").textContent === "0.310");
    await page.check("#f-weights-custom_on");
    for (let j = 0; j < 5; j++) await page.fill(`#f-weights-custom-${j}`, "1");
    // The note is already "normalised" after the fourth input (they sum to 4.06 then): wait
    // for the state after the last one.
    await until(page, () => /summed to 5\.0000, not 1, and were normalised/.test(document.getElementById("weights-note").textContent));
    assert.deepEqual((await page.evaluate(() => window.trackride.getSetup())).weights.custom, [1, 1, 1, 1, 1]);
    await page.uncheck("#f-weights-custom_on");
    await until(page, () => !/normalised/.test(document.getElementById("weights-note").textContent));
    assert.equal((await page.evaluate(() => window.trackride.getSetup())).weights.custom, null);
  });

  await t.test("the cost line shows the study's budget before running", async () => {
    const cost = await page.textContent("#cost-line");
    // The robust search's plan within its 60 000-evaluation budget (swarms and polish).
    assert.match(cost, /At most 56\u202f280 particle evaluations \(7 searches × 40 particles × 200 iterations, plus the restarts' polish\)/);
    assert.match(cost, /45\u202f176 steps/);
  });

  // How fast it is belongs to the benchmarks (scripts/bench-web), not to a test on a busy machine.
  await t.test("the quick simulate shows the baseline's indexes", async () => {
    await until(page, () => window.trackride.workerCount() === window.trackride.poolSize());
    await page.click("#quick-run");
    await until(page, () => /ms in a worker/.test(document.getElementById("quick-status").textContent));
    const pi = await page.$$eval("#quick-table tbody tr td.num", (tds) => tds.map((td) => td.textContent));
    assert.ok(Number(pi[0]) > 2 && Number(pi[0]) < 3, `PI1 ${pi[0]}`);
    await page.selectOption("#quick-method", "time");
    await page.click("#quick-run");
    await until(page, () => /time domain: \d+ ms in a worker/.test(document.getElementById("quick-status").textContent));
  });

  await t.test("the search method control sets setup.search.method, and the study runs that search", async () => {
    assert.equal(await page.inputValue("#f-search-method"), "robust");
    assert.equal(defaults.search, undefined, "the default search is left out of the set-up");
    await page.selectOption("#f-search-method", "paper");
    await until(page, () => window.trackride.getSetup().search?.method === "paper" && !document.getElementById("run-study").disabled);
    await page.fill("#f-pso-particles", "4");
    await page.fill("#f-pso-max_iterations", "3");
    await until(page, () => window.trackride.getSetup().pso.max_iterations === 3 && !document.getElementById("run-study").disabled);
    assert.equal(await runStudy(page), "done");
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(report.setup.search.method, "paper");
    // The paper's plain PSO: one swarm per optimum, no polish, nothing to compare.
    for (const o of [...report.singles, report.equal, report.expert]) {
      assert.equal(o.certificate.method, "paper");
      assert.equal(o.certificate.restarts, 1);
      assert.equal(o.certificate.polish_evaluations, 0);
      assert.equal(o.restart_histories.length, 1);
    }
    const verdicts = await page.$$eval('#cert-table td[data-cert="verdict"]', (tds) => tds.map((td) => td.textContent));
    assert.deepEqual(verdicts, Array(7).fill("one swarm"));
    await page.selectOption("#f-search-method", "robust");
    await until(page, () => window.trackride.getSetup().search === undefined);
    await page.click("#reset-setup");
    assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);
  });

  await t.test("the search length control sets setup.search.length, and the study spends up to that many budgets", async () => {
    assert.equal(await page.inputValue("#f-search-length"), "1");
    await page.fill("#f-pso-particles", "4");
    await page.fill("#f-pso-max_iterations", "6");
    await page.selectOption("#f-search-length", "2");
    await until(page, () => window.trackride.getSetup().search?.length === 2 && window.trackride.getSetup().pso.max_iterations === 6 && !document.getElementById("run-study").disabled);
    assert.equal(await runStudy(page), "done");
    const report = JSON.parse(await page.evaluate(() => window.trackride.lastReportJson()));
    assert.equal(report.setup.search.length, 2);
    // Every swarm may run twice the generations: 2 × 6 = 12, shared by the restarts.
    for (const o of report.singles) {
      const c = o.certificate;
      assert.ok(c.search_evaluations <= c.restarts * 4 * Math.ceil(12 / c.restarts), `${o.name}: ${c.search_evaluations}`);
      assert.ok(c.search_evaluations > c.restarts * 4 * Math.ceil(6 / c.restarts), `${o.name}: ${c.search_evaluations} needs the longer swarms`);
    }
    await page.selectOption("#f-search-length", "1");
    await until(page, () => window.trackride.getSetup().search === undefined);
    await page.click("#reset-setup");
    assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);
  });

  await t.test("keyboard: the skip link leads to Run, and Run starts from the keyboard", async () => {
    // A fresh load puts the keyboard's starting point at the top of the page.
    await page.reload();
    await pageReady(page);
    await page.keyboard.press("Tab");
    assert.equal(await page.evaluate(() => document.activeElement.className), "skip-link");
    await page.keyboard.press("Enter");
    await page.keyboard.press("Tab");
    assert.equal(await page.evaluate(() => document.activeElement.id), "run-study");
    await page.fill("#f-pso-particles", "4");
    await page.fill("#f-pso-max_iterations", "2");
    await until(page, () => window.trackride.getSetup().pso.max_iterations === 2 && !document.getElementById("run-study").disabled);
    await page.focus("#run-study");
    await page.keyboard.press("Enter");
    await until(page, () => window.trackride.runStatus() === "done");
  });

  await t.test("the layout holds at tablet width and nothing overflows the page", async () => {
    for (const width of [1280, 1024, 768]) {
      await page.setViewportSize({ width, height: 900 });
      await nextFrames(page);
      const overflow = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
      assert.ok(overflow <= 0, `${width} px: page is ${overflow} px wider than the window`);
    }
  });

  await t.test("the calibrated values are flagged with a pointer to the docs", async () => {
    const note = await page.textContent("#calibrated-note");
    assert.match(note, /GJB road levels/);
    assert.match(note, /baseline allocation/);
    assert.match(note, /tyre damping/);
    assert.match(note, /Calibrated, see docs/);
    assert.ok((await page.$$eval(".calibrated", (els) => els.length)) >= 3);
  });

  assertNoErrors(errors);
});

// Share links: a weight link and a whole-setup link restore exactly what they carry in a
// fresh browser, the whole-setup link reproduces the sharer's study bit for bit, and hostile,
// truncated or tampered links run nothing, change nothing and say what was wrong.
import assert from "node:assert/strict";
import { test } from "node:test";
import zlib from "node:zlib";
import { assertNoErrors, openPage } from "./browser.mjs";
import { pageReady, runStudy, setBudget, shownTable3, until } from "./helpers.mjs";

const WEIGHTS = [0.31, 0.142, 0.154, 0.334, 0.06];

/** The `s=` fragment for a set-up object, made the way the format says: raw DEFLATE + base64url. */
function setupFragment(obj) {
  return `#s=1.${zlib.deflateRawSync(Buffer.from(JSON.stringify(obj))).toString("base64url")}`;
}

test("a weight link opened in a fresh browser shows those weights", async (t) => {
  const { page, errors } = await openPage(t, `/#w=${WEIGHTS.join(",")}`);
  await pageReady(page);
  assert.deepEqual((await page.evaluate(() => window.trackride.getSetup())).weights.custom, WEIGHTS);
  assert.equal(await page.isChecked("#f-weights-custom_on"), true);
  for (let j = 0; j < 5; j++) assert.equal(await page.inputValue(`#f-weights-custom-${j}`), String(WEIGHTS[j]));
  assert.match(await page.textContent("#notice-link"), /Loaded custom weights from the link/);
  // Applied, the link leaves the address: the autosave owns the set-up from here on.
  assert.equal(await page.evaluate(() => location.hash), "");

  // An expert table (`e=`, percent-encoded as a mail program may leave it) through hashchange.
  await page.evaluate(() => (location.hash = "e=0.5%2C0.1%2C0.1%2C0.2%2C0.1;0.2,0.2,0.2,0.2,0.2"));
  await until(page, () => window.trackride.getSetup().weights.expert_table.length === 2);
  const w = (await page.evaluate(() => window.trackride.getSetup())).weights;
  assert.deepEqual(w, { expert_table: [[0.5, 0.1, 0.1, 0.2, 0.1], [0.2, 0.2, 0.2, 0.2, 0.2]], custom: null });
  assert.deepEqual(await page.$$eval("table.experts tfoot td.num", (tds) => tds.map((td) => td.textContent)), ["0.350", "0.150", "0.150", "0.200", "0.150"]);
  assert.match(await page.textContent("#notice-link"), /Loaded the expert weight table from the link/);

  // The page's own "weights only" link carries the table back.
  await page.click("#copy-weights-link");
  await until(page, () => document.getElementById("link-out").value !== "");
  const link = await page.inputValue("#link-out");
  assert.equal(new URL(link).hash, "#e=0.5,0.1,0.1,0.2,0.1;0.2,0.2,0.2,0.2,0.2");
  assertNoErrors(errors);
});

test("a whole-setup link reproduces the sharer's Table 3 exactly", async (t) => {
  const sharer = await openPage(t, "/");
  await sharer.context.grantPermissions(["clipboard-read", "clipboard-write"]);
  const { page } = sharer;
  await pageReady(page);
  await page.fill("#f-conditions-seed", "7");
  await page.selectOption("#f-conditions-road-spectrum-kind", "iso");
  await page.selectOption("#f-conditions-road-spectrum-class", "C");
  await setBudget(page, { particles: 8, iterations: 8 });
  const setup = await page.evaluate(() => window.trackride.getSetup());
  assert.equal(setup.conditions.seed, 7);
  assert.deepEqual(setup.conditions.road.spectrum, { kind: "iso", class: "C" });
  await page.click("#copy-setup-link");
  await until(page, () => /Copied the whole-set-up link/.test(document.getElementById("link-status").textContent));
  const link = await page.evaluate(() => navigator.clipboard.readText());
  assert.equal(link, await page.inputValue("#link-out"));
  assert.match(link, /^http:\/\/127\.0\.0\.1:\d+\/#s=1\.[A-Za-z0-9_-]+$/);
  assert.equal(await runStudy(page), "done");
  const theirs = await page.evaluate(() => window.trackride.lastReportJson());
  const theirTable = await shownTable3(page);

  // A fresh browser (no autosave, no cache) opens the link.
  const receiver = await openPage(t, new URL(link).pathname + new URL(link).hash);
  await pageReady(receiver.page);
  assert.deepEqual(await receiver.page.evaluate(() => window.trackride.getSetup()), setup);
  assert.match(await receiver.page.textContent("#notice-link"), /Loaded the whole set-up from the link/);
  assert.equal(await receiver.page.inputValue("#f-conditions-seed"), "7");
  assert.equal(await runStudy(receiver.page), "done");
  const ours = await receiver.page.evaluate(() => window.trackride.lastReportJson());
  assert.equal(JSON.parse(ours).complete, true);
  assert.deepEqual(JSON.parse(ours).table3, JSON.parse(theirs).table3);
  assert.equal(ours, theirs, "the whole report, bit for bit");
  assert.deepEqual(await shownTable3(receiver.page), theirTable);
  assertNoErrors(sharer.errors);
  assertNoErrors(receiver.errors);
});

test("hostile, truncated and tampered links run nothing and change nothing", async (t) => {
  const XSS = ['<script>window.__xss = 1; alert(1)</script>', '<img src=x onerror="window.__xss = 2; alert(2)">'];
  // A hostile link opened in a fresh browser: the first thing the page reads.
  const first = XSS[1];
  const { page, errors } = await openPage(t, `/#w=${encodeURIComponent(first)}`);
  const dialogs = [];
  page.on("dialog", (d) => {
    dialogs.push(d.message());
    d.dismiss().catch(() => {});
  });
  await pageReady(page);
  const defaults = await page.evaluate(() => window.trackride.getSetup());
  assert.match(await page.textContent("#notice-link.error .notice-text"), /This link could not be used: w: needs exactly 5 weights/);

  const clean = async (label) => {
    const state = await page.evaluate(() => ({
      xss: window.__xss ?? null,
      scripts: [...document.scripts].map((s) => s.getAttribute("src")),
      injected: document.querySelectorAll("img, iframe, object, embed, [onerror], [onload], [srcdoc]").length,
    }));
    assert.deepEqual(state, { xss: null, scripts: ["www/app.js"], injected: 0 }, label);
    assert.deepEqual(dialogs, [], `${label}: a dialog opened`);
  };
  await clean("fresh load");

  /** Opens `fragment` through hashchange; returns the error notice's text. */
  const open = async (fragment) => {
    await page.evaluate(() => document.getElementById("notice-link")?.remove());
    await page.evaluate((f) => (location.hash = f), fragment);
    await page.waitForSelector("#notice-link");
    assert.equal(await page.getAttribute("#notice-link", "role"), "alert");
    return page.textContent("#notice-link.error .notice-text");
  };

  // Every string field of a Setup carries a payload, alone and all at once. (The core names
  // a bad GJB road or ISO class by the spectrum it sits in.)
  const fields = [
    ["spectrum kind", "conditions.road.spectrum.kind", (s, x) => (s.conditions.road.spectrum = { kind: x })],
    ["GJB road", "conditions.road.spectrum", (s, x) => (s.conditions.road.spectrum = { kind: "gjb", road: x })],
    ["ISO class", "conditions.road.spectrum", (s, x) => (s.conditions.road.spectrum = { kind: "iso", class: x })],
    ["allocation mode", "design.mode", (s, x) => (s.design.mode = x)],
  ];
  for (const payload of XSS) {
    for (const [label, field, put] of fields) {
      const s = structuredClone(defaults);
      put(s, payload);
      const text = await open(setupFragment(s));
      assert.ok(text.startsWith(`This link could not be used: setup.${field}: `), `${label}: ${text}`);
      assert.match(text, /The set-up was not changed/);
      assert.ok(!text.includes("<"), `the message echoes no markup: ${text}`);
      await clean(`${label} = ${payload}`);
    }
    const all = structuredClone(defaults);
    all.conditions.road.spectrum = { kind: payload, road: payload, class: payload };
    all.design.mode = payload;
    all[payload] = payload;
    assert.match(await open(setupFragment(all)), /could not be used: setup\./);
    // And in the link's own syntax: as a key, as weights, as a table, as the s= payload.
    for (const f of [`${payload}=1`, `w=${payload}`, `e=${payload}`, `s=1.${payload}`, `s=${payload}`]) {
      assert.match(await open(encodeURIComponent(f).replace(/%3D/g, "=")), /could not be used: /);
    }
    await clean(`payload ${payload}`);
  }
  assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);

  // Starts a link carries (search.starts) are checked like every other field: one outside
  // the design box refuses the link by name, and the set-up stays.
  const n = defaults.vehicle.wheels.length;
  const start = { ks_n_per_m: Array(n).fill(defaults.design.baseline_ks_n_per_m), cs_ns_per_m: Array(n).fill(defaults.design.baseline_cs_ns_per_m) };
  const outside = structuredClone(defaults);
  outside.search = { starts: [start, { ...start, ks_n_per_m: [1, ...start.ks_n_per_m.slice(1)] }] };
  assert.match(await open(setupFragment(outside)), /could not be used: setup\.search\.starts\[2\]\.ks_n_per_m\[1\]: must be a number from 81600 to 339000 N\/m \(the design box\), got 1/);
  assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);

  // The page's own link to a non-default set-up, then cut short or altered.
  await page.fill("#f-conditions-seed", "7");
  await until(page, () => window.trackride.getSetup().conditions.seed === 7 && !document.getElementById("run-study").disabled);
  await page.click("#copy-setup-link");
  // Whether or not the clipboard takes it, the link shows in the box for copying by hand.
  await until(page, () => /Copied|in the box above/.test(document.getElementById("link-status").textContent));
  assert.equal(await page.isVisible("#link-out"), true);
  const good = new URL(await page.inputValue("#link-out")).hash;
  await page.click("#reset-setup");
  assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults);
  const bytes = Buffer.from(good.slice("#s=1.".length), "base64url");
  const flipped = Buffer.from(bytes);
  flipped[40] ^= 0xff;
  const cases = [
    ["truncated", good.slice(0, Math.floor(good.length / 2)), /truncated or corrupted/],
    ["cut at the dot", "#s=1.", /could not be used: s: /],
    ["tampered bytes", `#s=1.${flipped.toString("base64url")}`, /truncated or corrupted/],
    ["tampered version", good.replace("#s=1.", "#s=9."), /newer or other version/],
    ["too long", `#w=${"1".repeat(17 * 1024)}`, /too long/],
  ];
  for (const [label, fragment, want] of cases) {
    assert.match(await open(fragment), want, label);
    assert.deepEqual(await page.evaluate(() => window.trackride.getSetup()), defaults, `${label}: the set-up changed`);
  }
  // The untouched link still works in the same page (nothing got stuck).
  await page.evaluate(() => document.getElementById("notice-link")?.remove());
  await page.evaluate((f) => (location.hash = f), good);
  await until(page, () => window.trackride.getSetup().conditions.seed === 7);
  await clean("after all");
  assertNoErrors(errors);
});

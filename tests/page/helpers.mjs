// Shared steps of the page tests: drive the form, run a study, read the page's state, and run
// the native CLI on the same set-up for comparison.
import { execFile } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import path from "node:path";
import { promisify } from "node:util";
import { REPO_ROOT } from "./browser.mjs";

const run = promisify(execFile);

/** Waits for the page's core, form and worker pool. */
export async function pageReady(page, { timeout = 300_000 } = {}) {
  // page.evaluate has no timeout of its own: bound it, so a start-up that never ends fails
  // here, by name, instead of at the whole file's timeout.
  let timer;
  const hang = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Error(`pageReady: window.trackride.ready did not resolve within ${timeout / 1000} s`)), timeout);
  });
  try {
    await Promise.race([page.evaluate(() => window.trackride.ready), hang]);
  } finally {
    clearTimeout(timer);
  }
}

/**
 * Waits until `fn(arg)`, evaluated in the page, is truthy, and returns its value. Event-driven:
 * the condition is re-checked after every DOM change, input, click, and `trackride:state`
 * event the page dispatches (form validated, progress, report, run ended), never on a clock;
 * a rare re-check every 2 s only guards state no event announces. The timeout is a hang
 * detector, sized for a fully loaded machine: a condition that holds ends the wait at once.
 * Survives reloads (the listener is re-installed in the new document).
 */
export async function until(page, fn, arg = null, { timeout = 300_000 } = {}) {
  const t0 = Date.now();
  let last;
  while (Date.now() - t0 < timeout) {
    try {
      const seq = await page.evaluate(() => {
        if (!window.__pageEvents) {
          const ev = { seq: 0, waiters: [] };
          const bump = () => {
            ev.seq += 1;
            for (const r of ev.waiters.splice(0)) r();
          };
          new MutationObserver(bump).observe(document, { subtree: true, childList: true, characterData: true, attributes: true });
          for (const t of ["input", "change", "click", "trackride:state"]) window.addEventListener(t, bump, true);
          ev.after = (seq, ms) => (ev.seq > seq ? Promise.resolve() : new Promise((r) => (ev.waiters.push(r), setTimeout(r, ms))));
          window.__pageEvents = ev;
        }
        return window.__pageEvents.seq;
      });
      last = await page.evaluate(fn, arg);
      if (last) return last;
      await page.evaluate(([s, ms]) => window.__pageEvents.after(s, ms), [seq, 2000]);
    } catch (e) {
      // A navigation replaced the document (its listener with it): check again in the new one.
      if (!/context was destroyed|navigation|Target closed|closed/i.test(String(e?.message))) throw e;
      last = e;
      if (/Target closed|has been closed/i.test(String(e?.message))) throw e;
    }
  }
  throw new Error(`until: the page never reached ${fn.toString().slice(0, 200)} within ${timeout / 1000} s (last: ${last?.message ?? JSON.stringify(last)})`);
}

/** Waits for the page to render two more frames (layout and paint after a resize, say). */
export async function nextFrames(page) {
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
}

/** Sets the PSO budget (and the sweep) through the form inputs, as a user would. */
export async function setBudget(page, { particles, iterations, sweep = false }) {
  await page.fill("#f-pso-particles", String(particles));
  await page.fill("#f-pso-max_iterations", String(iterations));
  if (sweep) await page.check("#f-study-sweep");
  else await page.uncheck("#f-study-sweep");
  // The form validates on a short debounce; Run is enabled once the set-up is valid.
  await until(
    page,
    ([p, i]) => {
      const s = window.trackride.getSetup();
      return s.pso.particles === p && s.pso.max_iterations === i && !document.getElementById("run-study").disabled;
    },
    [particles, iterations],
  );
}

/** Clicks Run and waits until the study has ended; returns its status. */
export async function runStudy(page, timeout = 300_000) {
  const before = await page.evaluate(() => window.trackride.runsStarted());
  await page.click("#run-study");
  try {
    await until(page, (n) => window.trackride.runsStarted() > n && ["done", "cancelled", "failed"].includes(window.trackride.runStatus()), before, { timeout });
  } catch (e) {
    // Say where the run stood: did it start, which stage, what the pool did.
    const state = await page
      .evaluate(() => {
        const t = window.trackride;
        const p = t.progress();
        return { runsStarted: t.runsStarted(), status: t.runStatus(), phase: p?.phase, evaluations: p?.evaluations, pool: t.poolStats(), workers: t.workerCount(), error: t.lastRunError() };
      })
      .catch((err) => ({ unreadable: String(err?.message ?? err) }));
    e.message += ` — run state: ${JSON.stringify({ runsStartedBefore: before, ...state })}`;
    throw e;
  }
  return page.evaluate(() => window.trackride.runStatus());
}

/**
 * Runs `action` ("cancel" clicks Cancel; otherwise a fault mode for injectFault(mode, 2)) in
 * the page in the same frame the study reaches `phase`, so it lands early in that stage.
 */
export async function atPhase(page, phase, action) {
  await page.evaluate(
    ([phase, action]) =>
      new Promise((resolve, reject) => {
        const t0 = performance.now();
        const tick = () => {
          if (window.trackride.progress()?.phase === phase) {
            if (action === "cancel") document.getElementById("cancel-study").click();
            else window.trackride.injectFault(action, 2);
            resolve();
          } else if (window.trackride.runStatus() !== "running" || performance.now() - t0 > 300_000) {
            reject(new Error(`the study never reached phase ${phase}`));
          } else requestAnimationFrame(tick);
        };
        tick();
      }),
    [phase, action],
  );
}

export async function waitEnded(page, timeout = 300_000) {
  await until(page, () => ["done", "cancelled", "failed"].includes(window.trackride.runStatus()), null, { timeout });
}

/** Runs `trackride study` natively with the given flags; returns the parsed --json report. */
export async function cliStudy(flags) {
  const dir = mkdtempSync(path.join(tmpdir(), "trackride-cli-"));
  const file = path.join(dir, "report.json");
  try {
    await run("cargo", ["run", "--release", "--quiet", "--", "study", ...flags, "--json", file], {
      cwd: REPO_ROOT,
      maxBuffer: 64 * 1024 * 1024,
    });
    return JSON.parse(readFileSync(file, "utf8"));
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

/** Table 3 as shown: per row, the seven value cells' text, and which cell is highlighted. */
export async function shownTable3(page) {
  return page.$$eval("#table3 tbody tr", (rows) =>
    rows.map((tr) => {
      const cells = [...tr.querySelectorAll("td.v")];
      return { cells: cells.map((td) => td.querySelector(".num").textContent), best: cells.findIndex((td) => td.classList.contains("best")) };
    }),
  );
}

/**
 * For every drawn chart, how many canvas pixels carry a saturated (series) colour, so a plot
 * with only axes and grid counts as blank.
 */
export async function chartInk(page, selector = ".chart") {
  return page.$$eval(selector, (figs) =>
    figs.map((fig) => {
      const title = fig.querySelector("figcaption").textContent;
      const canvas = fig.querySelector(".chart-body canvas");
      if (!canvas) return { title, drawn: false, ink: 0 };
      const { width, height } = canvas;
      const px = canvas.getContext("2d").getImageData(0, 0, width, height).data;
      let ink = 0;
      for (let i = 0; i < px.length; i += 4) {
        const [r, g, b, a] = [px[i], px[i + 1], px[i + 2], px[i + 3]];
        if (a > 128 && Math.max(r, g, b) - Math.min(r, g, b) > 60) ink += 1;
      }
      return { title, drawn: true, ink, width, height };
    }),
  );
}

/**
 * Runs `action()` (a click) and returns the file it downloads: {name, text, path}, where
 * `path` is a copy under its suggested name (for setInputFiles), removed with the process.
 */
export async function download(page, action) {
  const [d] = await Promise.all([page.waitForEvent("download"), action()]);
  const dir = mkdtempSync(path.join(tmpdir(), "trackride-download-"));
  process.once("exit", () => rmSync(dir, { recursive: true, force: true }));
  const file = path.join(dir, d.suggestedFilename());
  await d.saveAs(file);
  return { name: d.suggestedFilename(), text: readFileSync(file, "utf8"), path: file };
}

/**
 * Polls `fn(arg)` in the page until it returns a truthy value, across reloads and
 * navigations the page makes by itself (waitForFunction gives up when the page navigates).
 */
export async function eventually(page, fn, arg, { timeout = 30_000, interval = 100 } = {}) {
  const t0 = Date.now();
  let last;
  while (Date.now() - t0 < timeout) {
    try {
      last = await page.evaluate(fn, arg);
      if (last) return last;
    } catch (e) {
      last = e;
    }
    await new Promise((r) => setTimeout(r, interval));
  }
  throw new Error(`eventually: timed out after ${timeout} ms (last: ${last?.message ?? JSON.stringify(last)})`);
}

/** Waits until a service worker controls the page and is activated (it then serves offline). */
export async function swControls(page) {
  await page.evaluate(async () => {
    await navigator.serviceWorker.ready;
    if (!navigator.serviceWorker.controller) {
      await new Promise((r) => navigator.serviceWorker.addEventListener("controllerchange", r, { once: true }));
    }
  });
  await page.waitForFunction(() => navigator.serviceWorker.controller?.state === "activated");
}

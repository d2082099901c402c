#!/usr/bin/env node
// Browser benchmark of the page (run by scripts/bench-web): serves the site, runs the default
// study (40 particles × 200 iterations, sweep off) in headless Chromium with the worker pool,
// and reports the wall time and the main thread's long tasks (PerformanceObserver "longtask")
// while it runs; then times the native CLI on the same study for comparison.
//
//   node scripts/bench-web.mjs [--runs N] [--no-native] [--json FILE]
//
// It times the steady evaluator in one Web Worker (fast, a generation at once, and the
// reference per-harmonic sum) before the studies and after them, against the native CLI's
// `bench --quick --wall` before the browser and after it (the same wall clock as the page's;
// `bench --quick`, per CPU second, is printed beside it), the higher of each pair, each the
// best of 8 windows of 0.2 s.
// Targets: wasm evaluate ≥ 60 % of native; default study ≤ 8 s on 2 workers (the median of
// --runs, default 3), no main-thread task over 50 ms. A JSON summary goes to FILE (default
// target/bench-web.json).
import { execFileSync } from "node:child_process";
import { existsSync, mkdirSync, readFileSync, writeFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { startServer } from "./static-server.mjs";
import { launch, collectErrors } from "../tests/page/browser.mjs";

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");
const args = process.argv.slice(2);
const runsAt = args.indexOf("--runs");
const runs = runsAt >= 0 ? Math.max(1, Number(args[runsAt + 1]) || 1) : 3;
const native = !args.includes("--no-native");
const jsonAt = args.indexOf("--json");
const jsonPath = jsonAt >= 0 ? args[jsonAt + 1] : path.join(ROOT, "target/bench-web.json");
// --duty FILE: the study runs on that duty cycle (a list of conditions or a whole object).
const dutyAt = args.indexOf("--duty");
const dutyFile = dutyAt >= 0 ? args[dutyAt + 1] : null;
const dutyJson = dutyFile ? JSON.parse(readFileSync(dutyFile, "utf8")) : null;
const duty = Array.isArray(dutyJson) ? { conditions: dutyJson } : dutyJson;
const studyTarget = duty ? 60 : 8;
let wasmRates = null;
let nativeRates = null;

const BIN = path.join(ROOT, "target/release/trackride");

/**
 * The steady evaluator's rates in one Web Worker: a dedicated instance of the page's own
 * compute worker (www/worker.js, a same-origin module worker as the page's CSP requires),
 * timed by its wall clock while the main thread only waits. 4.8 s in all: windows of 0.2 s,
 * the length `bench --quick` gives each of its windows (8 s over 5 evaluators × 8 windows).
 */
async function timeWasm(page) {
  return page.evaluate(
    () =>
      new Promise((resolve, reject) => {
        const w = new Worker(new URL("www/worker.js", location.href), { type: "module" });
        w.onerror = (e) => reject(new Error(`bench worker: ${e.message}`));
        w.onmessage = (ev) => {
          const m = ev.data;
          if (m.type === "ready") w.postMessage({ type: "bench", task: 1, min_ms: 4800 });
          else if (m.type === "done") {
            w.terminate();
            resolve(m.output);
          } else if (m.type === "failed" || m.type === "fatal") {
            w.terminate();
            reject(new Error(`bench worker: ${JSON.stringify(m.error ?? m.message)}`));
          }
        };
        w.postMessage({ type: "init" });
      }),
  );
}

function printWasm(when, r) {
  console.log(
    `bench-web: wasm steady evaluate ${when} (one worker, wall time, best of 8 windows): ${r.evaluate_per_s.toFixed(0)}/s; generation at once ${r.batch_per_s.toFixed(0)}/s; reference sum ${r.reference_per_s.toFixed(0)}/s (${(r.evaluate_per_s / r.reference_per_s).toFixed(2)}×)`,
  );
}
/**
 * The native CLI's steady `evaluate` rate per CPU second (`bench --quick`) and per wall second
 * (`bench --quick --wall`): the page can time its wasm by the wall clock only, so the ratio
 * holds it against native on the same clock; the CPU figure, which a busy machine distorts
 * less, is printed beside it.
 */
function nativeEvaluatePerS() {
  if (!existsSync(BIN)) execFileSync("cargo", ["build", "--release", "--quiet"], { cwd: ROOT, stdio: "inherit" });
  const rate = (extra) => {
    const quick = execFileSync(BIN, ["bench", "--quick", ...extra], { cwd: ROOT, encoding: "utf8" });
    const m = quick.match(/steady-state evaluate[^:]*: (\d+) evaluations/);
    return m ? Number(m[1]) : null;
  };
  return { cpu: rate([]), wall: rate(["--wall"]) };
}
// Native is timed just before the browser starts and again after it closes, the wasm before
// the studies and again after them, and each side's figure is its higher rate: both sides get
// the same number of windows of the same length, over the same stretch of time, so neither
// has more chances at a fast spell of a shared machine.
const nativeBefore = native ? nativeEvaluatePerS() : null;

const srv = await startServer({ root: ROOT, port: 0 });
const context = await launch();
const results = [];
try {
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = collectErrors(page);
  await page.goto(srv.url, { waitUntil: "load" });
  await page.evaluate(() => window.trackride.ready);
  const info = await page.evaluate(() => ({ pool: window.trackride.poolSize(), cores: navigator.hardwareConcurrency, ua: navigator.userAgent }));
  console.log(`bench-web: Chromium ${info.ua.match(/Chrome\/[\d.]+/)?.[0] ?? "?"}, ${info.cores} logical cores, pool of ${info.pool} workers`);
  // On load the page rates the baseline (the quick check) and times a few jobs for the cost
  // estimate, on its own workers: wait for both, so the timing below has the cores to itself.
  await page.waitForFunction(
    () => /steady state: \d+ ms in a worker/.test(document.getElementById("quick-status").textContent) && /measured here/.test(document.getElementById("cost-line").textContent),
    null,
    { timeout: 300_000, polling: 100 },
  );
  // The steady evaluator in one Web Worker, before the studies and again after them (as
  // native is timed before and after the browser; the higher of each is the figure).
  const wasmBefore = await timeWasm(page);
  printWasm("before the studies", wasmBefore);
  if (duty) {
    await page.evaluate((d) => window.trackride.setSetup({ ...window.trackride.getSetup(), duty: d }), duty);
    await page.waitForFunction(() => !document.getElementById("run-study").disabled && window.trackride.getSetup().duty);
    console.log(`bench-web: the study runs on a duty cycle of ${duty.conditions.length} conditions (${dutyFile})`);
  }
  for (let k = 0; k < runs; k++) {
    // Let the page settle (its start-up and cost calibration are not part of the run).
    await page.waitForTimeout(1500);
    await page.evaluate(() => {
      window.__bench = { tasks: [] };
      window.__bench.observer = new PerformanceObserver((list) => {
        for (const e of list.getEntries()) window.__bench.tasks.push({ start: e.startTime, duration: e.duration });
      });
      window.__bench.observer.observe({ type: "longtask", buffered: false });
      window.__bench.t0 = performance.now();
      // Long animation frames (over 50 ms) with the scripts in them, for BENCH_VERBOSE: which
      // handler ran, for how long, and how much of it was a forced style and layout.
      window.__bench.frames = [];
      window.__bench.frameObserver = new PerformanceObserver((list) => {
        for (const e of list.getEntries()) {
          if (e.duration <= 50) continue;
          const scripts = e.scripts.map((x) => `${x.invoker} (${x.sourceURL.split("/").pop()}:${x.sourceFunctionName}) ${x.duration.toFixed(0)} ms, forced layout ${x.forcedStyleAndLayoutDuration.toFixed(0)} ms`);
          const render = e.renderStart ? e.startTime + e.duration - e.renderStart : 0;
          window.__bench.frames.push({ start: e.startTime, duration: e.duration, render, scripts });
        }
      });
      window.__bench.frameObserver.observe({ type: "long-animation-frame" });
      // The results' pieces over 20 ms (www/dom.js's TaskQueue measures each one).
      window.__bench.pieces = [];
      window.__bench.pieceObserver = new PerformanceObserver((list) => {
        for (const e of list.getEntries()) if (e.duration > 20) window.__bench.pieces.push({ start: e.startTime, duration: e.duration, name: e.name });
      });
      window.__bench.pieceObserver.observe({ type: "measure" });
    });
    await page.click("#run-study");
    await page.waitForFunction(() => ["done", "cancelled", "failed"].includes(window.trackride.runStatus()), null, { timeout: 600_000, polling: 250 });
    // Results keep drawing for a moment after the study ends: that is part of the run too.
    await page.waitForTimeout(1500);
    const r = await page.evaluate(() => {
      window.__bench.observer.disconnect();
      window.__bench.frameObserver.disconnect();
      window.__bench.pieceObserver.disconnect();
      const s = window.trackride.lastRunStats();
      const tasks = window.__bench.tasks;
      return {
        status: s.status,
        wall_s: s.wall_ms / 1000,
        evaluations: s.evaluations,
        jobs: s.jobs,
        longtasks: tasks.length,
        longest_ms: tasks.reduce((m, t) => Math.max(m, t.duration), 0),
        tasks,
        frames: window.__bench.frames,
        pieces: window.__bench.pieces,
      };
    });
    results.push(r);
    console.log(
      `bench-web: run ${k + 1}: default study${duty ? ` on the duty cycle` : ""} ${r.status} in ${r.wall_s.toFixed(2)} s (${r.evaluations} evaluations, ${r.jobs} jobs); ` +
        `long tasks: ${r.longtasks}, longest ${r.longest_ms.toFixed(0)} ms`,
    );
    if (process.env.BENCH_VERBOSE) {
      for (const f of r.frames) console.log(`  long frame at ${(f.start / 1000).toFixed(2)} s: ${f.duration.toFixed(0)} ms (rendering ${f.render.toFixed(0)} ms): ${f.scripts.join("; ") || "no script over 5 ms"}`);
    }
    if (process.env.BENCH_VERBOSE) for (const p of r.pieces) console.log(`  results piece at ${(p.start / 1000).toFixed(2)} s: ${p.duration.toFixed(0)} ms (${p.name})`);
    if (process.env.BENCH_VERBOSE) for (const t of r.tasks) console.log(`  longtask at ${(t.start / 1000).toFixed(2)} s: ${t.duration.toFixed(0)} ms`);
  }
  const wasmAfter = await timeWasm(page);
  printWasm("after the studies", wasmAfter);
  wasmRates = Object.fromEntries(Object.keys(wasmBefore).map((k) => [k, Math.max(wasmBefore[k], wasmAfter[k])]));
  wasmRates.before = wasmBefore;
  wasmRates.after = wasmAfter;
  if (errors.length) console.log(`bench-web: page errors:\n${errors.map((e) => `  ${e.text}`).join("\n")}`);
} finally {
  await context.close();
  await srv.close();
}

let nativeStudy = null;
if (native) {
  const after = nativeEvaluatePerS();
  const higher = (k) => Math.max(nativeBefore?.[k] ?? 0, after?.[k] ?? 0) || null;
  const [perWall, cpu] = [higher("wall"), higher("cpu")];
  nativeRates = perWall ? { evaluate_per_s: perWall, per_cpu_s: cpu, before: nativeBefore, after } : null;
  if (nativeRates && wasmRates) {
    const ratio = wasmRates.evaluate_per_s / perWall;
    console.log(
      `bench-web: native steady evaluate ${perWall}/s per wall second (the higher of ${nativeBefore?.wall}/s before the browser and ${after?.wall}/s after), ${cpu}/s per CPU second (${nativeBefore?.cpu}, ${after?.cpu}); wasm ${wasmRates.evaluate_per_s.toFixed(0)}/s (the higher of before and after the studies); wasm/native ${(100 * ratio).toFixed(0)} % on the wall clock (target ≥ 60 %: ${ratio >= 0.6 ? "met" : "MISSED"}), ${cpu ? (100 * (wasmRates.evaluate_per_s / cpu)).toFixed(0) : "–"} % of the CPU-second rate`,
    );
  }
  const out = execFileSync(BIN, ["study", ...(duty ? ["--duty", dutyFile] : [])], { cwd: ROOT, encoding: "utf8" });
  const wall = out.match(/wall time ([\d.]+) s on (\d+) thread/);
  console.log(`bench-web: native default study: ${wall ? `${wall[1]} s on ${wall[2]} thread(s)` : "(no timing line)"}`);
  nativeStudy = wall ? { wall_s: Number(wall[1]), threads: Number(wall[2]) } : null;
}

// The study's figure is the median run (a shared machine has slow spells; the range is
// printed with it); the long-task figure is the longest task of any run.
const walls = results.map((r) => r.wall_s).sort((a, b) => a - b);
const median = walls.length % 2 ? walls[(walls.length - 1) / 2] : (walls[walls.length / 2 - 1] + walls[walls.length / 2]) / 2;
const worst = walls[walls.length - 1];
const longest = results.reduce((m, r) => Math.max(m, r.longest_ms), 0);
console.log(
  `bench-web: browser study: ${median.toFixed(2)} s, the median of ${walls.length} run${walls.length === 1 ? "" : "s"} (${walls[0].toFixed(2)}–${worst.toFixed(2)} s; target ≤ ${studyTarget} s: ${median <= studyTarget ? "met" : "MISSED"}), longest main-thread task ${longest.toFixed(0)} ms (target ≤ 50 ms: ${longest <= 50 ? "met" : "MISSED"})`,
);
const summary = {
  wasm: wasmRates,
  native: nativeRates,
  wasm_over_native: wasmRates && nativeRates ? wasmRates.evaluate_per_s / nativeRates.evaluate_per_s : null,
  duty: duty ? { file: dutyFile, conditions: duty.conditions.length } : null,
  browser_study: results.map(({ tasks, ...r }) => r),
  browser_study_median_s: median,
  browser_study_worst_s: worst,
  longest_main_thread_task_ms: longest,
  native_study: nativeStudy,
  targets: { wasm_over_native: 0.6, browser_study_s: studyTarget, longest_task_ms: 50, native_evaluate_per_s: 10000, generation_per_s: 12000 },
};
mkdirSync(path.dirname(jsonPath), { recursive: true });
writeFileSync(jsonPath, JSON.stringify(summary, null, 2) + "\n");
console.log(`bench-web: summary written to ${jsonPath}`);

#!/usr/bin/env node
// Browser benchmark of the page (run by scripts/bench-web): serves the site, runs the default
// study (40 particles × 200 iterations, sweep off) in headless Chromium with the worker pool,
// and reports the wall time and the main thread's long tasks (PerformanceObserver "longtask")
// while it runs; then times the native CLI on the same study for comparison.
//
//   node scripts/bench-web.mjs [--runs N] [--no-native]
//
// Targets (issue 4): ≤ 30 s in the browser on 2 cores, no main-thread task over 100 ms.
import { execFileSync } from "node:child_process";
import { existsSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { startServer } from "./static-server.mjs";
import { launch, collectErrors } from "../tests/page/browser.mjs";

const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");
const args = process.argv.slice(2);
const runsAt = args.indexOf("--runs");
const runs = runsAt >= 0 ? Math.max(1, Number(args[runsAt + 1]) || 1) : 1;
const native = !args.includes("--no-native");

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
    });
    await page.click("#run-study");
    await page.waitForFunction(() => ["done", "cancelled", "failed"].includes(window.trackride.runStatus()), null, { timeout: 600_000, polling: 250 });
    // Results keep drawing for a moment after the study ends: that is part of the run too.
    await page.waitForTimeout(1500);
    const r = await page.evaluate(() => {
      window.__bench.observer.disconnect();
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
      };
    });
    results.push(r);
    console.log(
      `bench-web: run ${k + 1}: default study ${r.status} in ${r.wall_s.toFixed(2)} s (${r.evaluations} evaluations, ${r.jobs} jobs); ` +
        `long tasks: ${r.longtasks}, longest ${r.longest_ms.toFixed(0)} ms`,
    );
    if (process.env.BENCH_VERBOSE) for (const t of r.tasks) console.log(`  longtask at ${(t.start / 1000).toFixed(2)} s: ${t.duration.toFixed(0)} ms`);
  }
  if (errors.length) console.log(`bench-web: page errors:\n${errors.map((e) => `  ${e.text}`).join("\n")}`);
} finally {
  await context.close();
  await srv.close();
}

if (native) {
  const bin = path.join(ROOT, "target/release/trackride");
  if (!existsSync(bin)) execFileSync("cargo", ["build", "--release", "--quiet"], { cwd: ROOT, stdio: "inherit" });
  const out = execFileSync(bin, ["study"], { cwd: ROOT, encoding: "utf8" });
  const wall = out.match(/wall time ([\d.]+) s on (\d+) thread/);
  console.log(`bench-web: native default study: ${wall ? `${wall[1]} s on ${wall[2]} thread(s)` : "(no timing line)"}`);
}

const worst = results.reduce((m, r) => Math.max(m, r.wall_s), 0);
const longest = results.reduce((m, r) => Math.max(m, r.longest_ms), 0);
console.log(`bench-web: targets: wall ≤ 30 s (${worst <= 30 ? "met" : "MISSED"}: ${worst.toFixed(2)} s), longest main-thread task ≤ 100 ms (${longest <= 100 ? "met" : "MISSED"}: ${longest.toFixed(0)} ms)`);

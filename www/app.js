// trackride's page: wires the set-up form, the worker pool, the study driver and the result
// views together. The main thread only coordinates: the core's Study driver here hands out
// jobs, the workers (pool.js, worker.js) compute them, and the views draw what comes back.
//
// For tests and scripts the page exposes `window.trackride`:
//   ready             Promise, resolves once the core, the form and the worker pool are up
//   getSetup()        the whole set-up (Setup schema, see src/setup.rs); setSetup(obj) replaces it
//   build             {version, build} of the running site (www/build.json), null until read
//   lastReport()      the report on screen: the current or last study's StudyReport (plain
//                     object), or one imported from a project file; null before either
//   lastReportJson()  the current or last study's report as JSON text, byte-identical to
//                     `trackride study --json` (null for an imported report)
//   progress()        Study.progress() of the current or last study, or null
//   runStatus()       "running" | "done" | "cancelled" | "failed" | null (no study yet)
//   lastRunStats()    {status, wall_ms, evaluations, jobs} of the last study, or null
//   poolSize()        workers the pool runs at full strength: min(hardwareConcurrency, 8)
//   workerCount()     workers alive now (0 after a cancel until the next task re-spawns them)
//   poolStats()       {dispatched, completed, respawned, retried, compute_ms} task counters and
//                     the workers' summed compute time
//   injectFault(mode, times)  test hook: the next worker task crashes its worker ("die") or
//                     fails ("throw"), `times` times in a row (2 = the retry fails too)
//   killWorker()      test hook: terminates the busiest worker mid-job (the pool replaces it
//                     and retries its job); the number of tasks it held, or null if none was busy
//   wasmMemory()      Promise of {main, workers: [bytes per started worker]}: the byte size
//                     of each wasm instance's memory (it grows in 64 KiB pages, never shrinks)
//   weightPresets()   the user's saved weight presets
import init, * as core from "./pkg/trackride.js";
import { throttle } from "./dom.js";
import { fmtCount, fmtDuration, fmtFixed } from "./format.js";
import { Links } from "./links.js";
import { Notices } from "./notices.js";
import { registerServiceWorker } from "./offline.js";
import { WorkerPool } from "./pool.js";
import { Presets } from "./presets.js";
import { PHASE_TEXT, ProgressView } from "./progress.js";
import { ProjectFiles } from "./project.js";
import { QuickCheck } from "./quick.js";
import { Results } from "./results.js";
import { getSetup, mountSetupForm, setSetup } from "./setup-form.js";
import { Autosave, restoreSetup } from "./storage.js";
import { StudyRun } from "./study-run.js";

const POOL_SIZE = Math.max(1, Math.min(navigator.hardwareConcurrency || 2, 8));

const $ = (id) => document.getElementById(id);

/**
 * Compiles the core once; the module goes to every worker, so none downloads or compiles it
 * again. Returns the module and this thread's wasm memory.
 */
async function loadCore() {
  const url = new URL("./pkg/trackride_bg.wasm", import.meta.url);
  let module;
  try {
    module = await WebAssembly.compileStreaming(fetch(url));
  } catch {
    // A host that serves .wasm without application/wasm: compile from the bytes instead.
    const res = await fetch(url);
    module = await WebAssembly.compile(await res.arrayBuffer());
  }
  const wasm = await init({ module_or_path: module });
  return { module, memory: wasm.memory };
}

let form;
let pool;
let results;
let progressView;
let quick;
let current = null;
/** A report from an imported project file, on screen until the next study starts. */
let imported = null;
let lastStats = null;
let notices;
let autosave;
let links;
let presets;
let project;
let mainMemory = null;
let buildInfo = null;
/** Measured particle evaluations per second and worker, for the cost estimate. */
let rate = null;
let rateKey = null;
let lastInfo = null;

function announce(text) {
  $("status").textContent = text;
}

function costText(info, setup) {
  if (!info) return "Fix the set-up to see the cost of a study.";
  const p = setup.pso;
  const parts = [
    `At most ${fmtCount(info.evaluations_at_most)} particle evaluations (7 searches × ${p.particles} particles × ${p.max_iterations} iterations),`,
    ` then 3 time-domain simulations of ${fmtCount(info.time_steps)} steps each`,
    info.sweep_points ? ` and ${info.sweep_points} sweep points.` : ".",
    ` Window ${fmtFixed(info.window_s, 2)} s = ${info.periods} road period${info.periods === 1 ? "" : "s"} of ${fmtFixed(info.period_s, 3)} s, starting at ${fmtFixed(info.window_start_s, 2)} s; step ${fmtFixed(info.time_step_s * 1e3, 4)} ms.`,
  ];
  if (rate) {
    const s = info.evaluations_at_most / (rate * pool.size);
    parts.push(` Searching takes at most about ${fmtDuration(s)} on ${pool.size} worker${pool.size === 1 ? "" : "s"} (${fmtCount(rate)} evaluations/s each, measured here); runs that stall stop sooner.`);
  }
  return parts.join("");
}

function updateCost() {
  $("cost-line").textContent = costText(lastInfo, getSetup());
}

// What an evaluation costs depends on the vehicle, the road and the window, not on the PSO
// or the weights: re-measure only when those change, and never during a study.
const calibrate = throttle(async () => {
  if (current?.status === "running" || !lastInfo) return;
  const setup = getSetup();
  const key = JSON.stringify([setup.vehicle, setup.conditions, setup.constraints, setup.design.mode]);
  if (key === rateKey) return;
  let study;
  try {
    study = new core.Study(setup);
    const jobs = study.next_jobs(Math.min(setup.pso.particles, 20)).slice(0, 6);
    pool.setSetup(setup);
    // The first job also builds the worker's road plan, and V8 optimises the wasm only once
    // it runs hot: time several jobs and keep the fastest.
    let best = Infinity;
    for (const job of jobs) {
      // A study started meanwhile owns the workers (and their set-up) now.
      if (current?.status === "running") return;
      const { ms } = await pool.run(job);
      best = Math.min(best, ms / job.task.allocations.length);
    }
    rate = 1000 / Math.max(best, 1e-6);
    rateKey = key;
    updateCost();
  } catch {
    // Cancelled or a worker fault: the estimate simply waits for the next change.
  } finally {
    study?.free();
  }
}, 800);

/** The report the results show: the current or last study's, or an imported one. */
function reportOnScreen() {
  return current ? current.report() : imported;
}

function setRunning(running) {
  $("run-study").disabled = running || Boolean(form.error);
  $("cancel-study").disabled = !running;
  $("reset-setup").disabled = running;
  form.setDisabled(running);
  presets.setBusy(running);
  project.setBusy(running);
  if (!running) {
    project.refresh();
    links.idle();
  }
}

/** Puts a report from a project file on screen, as a finished study's would be. */
function showImportedReport(report, fileName) {
  current?.study.free();
  current = null;
  imported = report;
  lastStats = null;
  progressView.reset();
  results.reset(report.setup);
  const state = report.complete ? "complete" : report.cancelled ? "cancelled part way" : "partial";
  const text = `Showing the report saved in “${fileName}” (${state}); running the study recomputes it.`;
  results.render(report, text);
  quick.setReport(report);
  announce(text);
}

function statusFor(run, p) {
  const el = ((run.endedAt || performance.now()) - run.startedAt) / 1000;
  if (run.status === "done") return `Study finished in ${fmtDuration(el)} (${fmtCount(p.evaluations)} evaluations).`;
  if (run.status === "cancelled") return `Cancelled after ${fmtDuration(el)}; the finished parts are kept below.`;
  if (run.status === "failed") {
    const { field, message } = run.error;
    const where = field && field !== "study" && field !== "internal" ? `${field}: ` : "";
    return `The study stopped: ${where}${message}. The finished parts are kept below.`;
  }
  return `Running: ${PHASE_TEXT[p.phase] ?? p.phase}.`;
}

async function startRun() {
  if (current?.status === "running") return;
  if (form.error) {
    form.focusError();
    return;
  }
  const setup = getSetup();
  current?.study.free();
  current = null;
  imported = null;
  let run;
  try {
    run = new StudyRun({ Study: core.Study, setup, pool });
  } catch (e) {
    announce(`Cannot start: ${e?.field ?? "setup"}: ${e?.message ?? e}`);
    return;
  }
  current = run;
  results.reset(setup);
  progressView.reset();
  setRunning(true);
  let lastPhase = null;
  let lastKey = null;
  const drawReport = throttle(() => {
    if (current !== run) return;
    const report = run.report();
    results.render(report, statusFor(run, run.progress()));
    quick.setReport(report);
  }, 300);
  const refresh = () => {
    if (current !== run) return;
    const p = run.progress();
    const ended = run.status === "running" ? null : run.status;
    progressView.update(p, ((run.endedAt || performance.now()) - run.startedAt) / 1000, ended);
    if (p.phase !== lastPhase) {
      lastPhase = p.phase;
      if (!ended) announce(statusFor(run, p));
    }
    // The report grows when a search finishes, a stage changes or a finish job lands.
    const key = `${p.phase}|${p.runs.map((r) => r.state).join(",")}|${p.finish_done}`;
    if (key !== lastKey) {
      lastKey = key;
      drawReport();
    }
  };
  run.onUpdate = throttle(refresh, 150);
  announce("Study started: single-index searches (e0).");
  const { status } = await run.start();
  run.onUpdate.cancel();
  refresh();
  drawReport.flush();
  if (current === run) {
    const report = run.report();
    results.render(report, statusFor(run, run.progress()));
    quick.setReport(report);
    const p = run.progress();
    lastStats = { status, wall_ms: run.endedAt - run.startedAt, evaluations: p.evaluations, jobs: run.jobsCompleted };
    announce(statusFor(run, p));
  }
  setRunning(false);
}

function cancelRun() {
  if (current?.status === "running") current.cancel();
}

/**
 * The set-up to start from: the autosaved one when it can be read, else the defaults; a
 * share link in the address then applies over it. Nothing here can lose the user's work:
 * an unreadable autosave is kept aside (storage.js) and a bad link changes nothing.
 */
function restoreState() {
  const restored = restoreSetup(core);
  if (restored.setup) {
    setSetup(restored.setup);
  } else if (restored.error) {
    const { field, message } = restored.error;
    notices.show("autosave", `The set-up saved in this browser could not be restored (${field}: ${message}). The page starts from the defaults; the stored copy was kept aside.`, { kind: "error" });
  }
  let lastValid = form.error ? form.defaults() : getSetup();
  autosave = new Autosave(core, () => getSetup());
  autosave.onFail = () =>
    notices.show("autosave", "This browser does not allow the page to save here, so the set-up will not survive a reload; export a project file to keep it.", { kind: "error" });
  form.onChange(({ error, setup }) => {
    if (error) return;
    lastValid = setup;
    autosave.schedule(setup);
  });
  links = new Links({ core, form, notices, getBase: () => lastValid, isBusy: () => current?.status === "running", root: $("share") });
  links.applyFromLocation();
}

async function main() {
  const { module, memory } = await loadCore();
  mainMemory = memory;
  $("loading")?.remove();
  notices = new Notices($("notices"));
  form = mountSetupForm($("setup-form"), core, $("setup-problem"));
  restoreState();
  presets = new Presets($("presets-body"), { core, form, notices });
  project = new ProjectFiles($("share"), { core, form, getReport: reportOnScreen, showReport: showImportedReport });
  pool = new WorkerPool({ size: POOL_SIZE, module });
  pool.onWorkers = (n) => ($("workers").textContent = `${n} of ${pool.size} worker${pool.size === 1 ? "" : "s"} running`);
  pool.ensure();
  progressView = new ProgressView($("progress"));
  results = new Results($("results"), { table3: (r) => core.table3_csv(r), sweep: (r) => core.sweep_csv(r) });
  quick = new QuickCheck($("quick-body"), { pool, getSetup, getReport: reportOnScreen, canRun: () => !form.error });
  form.onChange(({ error, info }) => {
    lastInfo = error ? null : info;
    updateCost();
    if (current?.status !== "running") $("run-study").disabled = Boolean(error);
    if (!error) calibrate();
  });
  // The form validated once while mounting, before the listener existed.
  lastInfo = form.error ? null : core.setup_info(getSetup());
  updateCost();
  calibrate();
  $("run-study").addEventListener("click", startRun);
  $("cancel-study").addEventListener("click", cancelRun);
  $("reset-setup").addEventListener("click", () => setSetup(form.defaults()));
  for (const id of ["copy-weights-link", "copy-setup-link", "export-project", "import-project"]) $(id).disabled = false;
  setRunning(false);
  announce("Ready. Set up the vehicle and the road, then run the study.");
  fetch(new URL("./build.json", import.meta.url))
    .then((r) => (r.ok ? r.json() : null))
    .then((b) => {
      if (!b) return;
      buildInfo = { version: String(b.version), build: String(b.build) };
      $("build").textContent = `${buildInfo.version} (build ${buildInfo.build})`;
    })
    .catch(() => {});
  registerServiceWorker({
    notices,
    // Reloading loses nothing when no study ran and no report was imported in this visit.
    canReload: () => current === null && imported === null,
    beforeReload: () => autosave.flush(),
  });
}

const ready = main().catch((e) => {
  announce(`trackride could not start: ${e?.message ?? e}`);
  throw e;
});

window.trackride = {
  ready,
  getSetup: () => getSetup(),
  setSetup: (obj) => setSetup(obj),
  get build() {
    return buildInfo;
  },
  lastReport: () => reportOnScreen(),
  lastReportJson: () => current?.reportJson() ?? null,
  progress: () => current?.progress() ?? null,
  runStatus: () => current?.status ?? null,
  lastRunStats: () => lastStats,
  poolSize: () => pool?.size ?? POOL_SIZE,
  workerCount: () => pool?.workerCount ?? 0,
  poolStats: () => ({ ...pool.stats }),
  injectFault: (mode, times = 1) => pool.injectFault(mode, times),
  killWorker: () => pool.killWorker(),
  wasmMemory: async () => ({ main: mainMemory?.buffer.byteLength ?? 0, workers: await pool.memory() }),
  weightPresets: () => presets.list(),
};

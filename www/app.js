// trackride's page: wires the set-up form, the worker pool, the study driver and the result
// views together. The main thread only coordinates and draws: the core's Study driver runs in
// a worker of its own (driver.js) and hands out jobs, the pool's workers (pool.js, worker.js)
// compute them, and the views draw what comes back. Every worker task has a time budget
// (budgets.js); a task past it is stopped and named, and the set-up and results stay.
//
// For tests and scripts the page exposes `window.trackride`:
//   ready             Promise, resolves once the core, the form and the worker pool are up
//   getSetup()        the whole set-up (Setup schema, see src/setup.rs); setSetup(obj) replaces it
//   build             {version, build} of the running site (www/build.json), null until read
//   lastReport()      the report on screen: the current or last study's StudyReport (plain
//                     object), or one imported from a project file; null before either
//   lastReportJson()  the current or last study's report as JSON text, byte-identical to
//                     `trackride study --json` (null for an imported report)
//   progress()        the driver's last Progress of the current or last study, or null
//   runStatus()       "running" | "done" | "cancelled" | "failed" | null (no study yet);
//                     "running" until the page has shown the end (summary scrolled into view,
//                     set-up enabled again)
//   lastRunStats()    {status, wall_ms, evaluations, jobs} of the last study, or null
//   runsStarted()     how many studies this visit started
//   poolSize()        workers the pool runs at full strength: min(hardwareConcurrency, 8)
//   workerCount()     workers alive now (0 after a cancel until the next task re-spawns them)
//   poolStats()       {dispatched, completed, respawned, retried, timed_out, compute_ms} task
//                     counters and the workers' summed compute time
//   lastRunError()    the error that ended the last failed study: {kind: "input" | "fault" |
//                     "timeout", field?, step?, message}, or null
//   injectFault(mode, times)  test hook: the next worker task crashes its worker ("die"),
//                     fails ("throw") or never returns ("stall"), `times` times in a row
//                     (2 = the retry fails too); mode "stall-driver": the study driver's next
//                     call never returns
//   budgets           the live time budgets (budgets.js, ms); tests lower them to reach the
//                     timeout path quickly
// The page dispatches a `trackride:state` event on window whenever that state moves.
//   killWorker()      test hook: terminates the busiest worker mid-job (the pool replaces it
//                     and retries its job); the number of tasks it held, or null if none was busy
//   wasmMemory()      Promise of {main, driver, workers: [bytes per started worker]}: the byte size
//                     of each wasm instance's memory (it grows in 64 KiB pages, never shrinks)
//   weightPresets()   the user's saved weight presets
//   front()           the trade-off front (front.js): {status, runs, progress, report, csv,
//                     picked, error, wall_ms} of the current or last front
import init, * as core from "./pkg/trackride.js";
import { afterNextFrame, nextTask, throttle } from "./dom.js";
import { fmtCount, fmtDuration, fmtFixed } from "./format.js";
import { Links } from "./links.js";
import { Notices } from "./notices.js";
import { registerServiceWorker } from "./offline.js";
import { budgets, jobBudgetMs, jobStep } from "./budgets.js";
import { DriverClient } from "./driver.js";
import { BudgetExceeded, describe, InputProblem, toWire } from "./errors.js";
import { WorkerPool } from "./pool.js";
import { FrontPanel } from "./front.js";
import { Presets } from "./presets.js";
import { PHASE_TEXT, ProgressView } from "./progress.js";
import { ProjectFiles } from "./project.js";
import { QuickCheck } from "./quick.js";
import { RidePanel } from "./ride.js";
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
let driver;
let results;
let progressView;
let quick;
/** The ride-limit table and the obstacle chart (ride.js). */
let ride;
/** The trade-off front (front.js). */
let front;
let current = null;
/** True while a finished study's end is being shown (Results.revealTop): not yet idle. */
let finishing = false;
/** Whether a study runs or its end is still being shown: nothing may start another. */
const studyBusy = () => current?.status === "running" || finishing;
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
/** Studies started in this visit. */
let runsStarted = 0;

/** Tells listeners (the page tests' `until`) that the page's state moved. */
const stateChanged = () => window.dispatchEvent(new Event("trackride:state"));

function announce(text) {
  $("status").textContent = text;
}

/** The cap counts the robust search's polish (and its restarts' rounding) on top of the swarms. */
function polishText(total, swarms) {
  return total > swarms ? ", plus the restarts' polish" : "";
}

function costText(info, setup) {
  if (!info) return "Fix the set-up to see the cost of a study.";
  const p = setup.pso;
  // The search length multiplies the robust search's generations (the paper's search has none).
  const length = setup.search?.method === "paper" ? 1 : (setup.search?.length ?? 1);
  const iterations = `${p.max_iterations}${length > 1 ? ` × ${length} (search length)` : ""} iterations`;
  const parts = [
    `At most ${fmtCount(info.evaluations_at_most)} particle evaluations (7 searches × ${p.particles} particles × ${iterations}${polishText(info.evaluations_at_most, 7 * p.particles * p.max_iterations * length)}),`,
    setup.duty ? ` each rated in all ${setup.duty.conditions.length} conditions of the duty cycle (one steady evaluation per condition),` : "",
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
  const key = JSON.stringify([setup.vehicle, setup.conditions, setup.constraints, setup.design.mode, setup.duty ?? null]);
  if (key === rateKey) return;
  try {
    const jobs = (await driver.call("probe", { setup, count: Math.min(setup.pso.particles, 20) }, { step: "preparing the cost estimate", budgetMs: budgets.startStudyMs })).slice(0, 6);
    if (current?.status === "running") return;
    pool.setSetup(setup);
    // The first job also builds the worker's road plan, and V8 optimises the wasm only once
    // it runs hot: time several jobs and keep the fastest.
    let best = Infinity;
    for (const job of jobs) {
      // A study started meanwhile owns the workers (and their set-up) now.
      if (current?.status === "running") return;
      const { ms } = await pool.run(job, { step: `timing the cost estimate (${jobStep(job)})`, budgetMs: jobBudgetMs(job) });
      best = Math.min(best, ms / job.allocation_count);
    }
    rate = 1000 / Math.max(best, 1e-6);
    rateKey = key;
    updateCost();
  } catch {
    // Cancelled, a fault or a timeout: the estimate simply waits for the next change.
  }
}, 800);

/** The report the results show: the current or last study's, or an imported one. */
function reportOnScreen() {
  return current ? current.lastSnapshot?.report ?? null : imported;
}

function setRunning(running) {
  $("run-study").disabled = running || Boolean(form.error);
  $("cancel-study").disabled = !running;
  $("reset-setup").disabled = running;
  form.setDisabled(running);
  presets.setBusy(running);
  project.setBusy(running);
  front?.setStudyRunning(running);
  results.setRunning(running);
  if (!running) {
    project.refresh();
    links.idle();
  }
}

/** Puts a report from a project file on screen, as a finished study's would be. */
function showImportedReport(report, fileName) {
  current = null;
  imported = report;
  lastStats = null;
  progressView.reset();
  results.reset(report.setup);
  const state = report.complete ? "complete" : report.cancelled ? "cancelled part way" : "partial";
  const text = `Showing the report saved in “${fileName}” (${state}); running the study recomputes it.`;
  results.render(report, text);
  quick.setReport(report);
  ride.setReport(report);
  announce(text);
}

function statusFor(run, p) {
  const el = ((run.endedAt || performance.now()) - run.startedAt) / 1000;
  if (run.status === "done") return `Study finished in ${fmtDuration(el)} (${fmtCount(p?.evaluations ?? 0)} evaluations).`;
  if (run.status === "cancelled") return `Cancelled after ${fmtDuration(el)}; the finished parts are kept below.`;
  if (run.status === "failed") {
    const e = run.error;
    if (e instanceof BudgetExceeded) {
      return `The study stopped: ${e.message}. The core did not return in time for this set-up, so the page stopped waiting rather than freeze; the set-up and the finished parts are kept below.`;
    }
    if (e instanceof InputProblem) return `The study stopped: ${e.field}: ${e.message}. The finished parts are kept below.`;
    return `The study stopped: ${describe(e)}. The finished parts are kept below.`;
  }
  return `Running: ${PHASE_TEXT[p?.phase] ?? p?.phase ?? "starting"}.`;
}

async function startRun() {
  if (studyBusy() || front?.busy) return;
  if (form.error) {
    form.focusError();
    return;
  }
  // Read before anything below changes the page: reading it after would force a layout.
  const scrollAtStart = window.scrollY;
  const setup = getSetup();
  imported = null;
  const run = new StudyRun({ driver, setup, pool });
  current = run;
  runsStarted += 1;
  setRunning(true);
  announce("Study started: single-index searches (e0).");
  // The click's task ends here, with only the controls' new state to style: clearing the
  // results (tables, charts, the sweep) restyles and lays out much of the page, and together
  // they made one task of about 55 ms on a 2-core machine. `current` is running by now, so
  // nothing can start another run meanwhile; Cancel waits until this one has started.
  $("cancel-study").disabled = true;
  await nextTask();
  results.reset(setup);
  progressView.reset();
  $("cancel-study").disabled = false;
  let lastPhase = null;
  // The driver's worker builds the report; this thread draws it when it arrives.
  run.onReport = () => {
    if (current !== run || !run.lastSnapshot) return;
    const { report } = run.lastSnapshot;
    results.render(report, statusFor(run, run.lastProgress));
    quick.setReport(report);
  ride.setReport(report);
    stateChanged();
  };
  const refresh = () => {
    if (current !== run) return;
    const p = run.lastProgress;
    if (!p) return;
    const ended = run.status === "running" ? null : run.status;
    progressView.update(p, ((run.endedAt || performance.now()) - run.startedAt) / 1000, ended);
    if (p.phase !== lastPhase) {
      lastPhase = p.phase;
      if (!ended) announce(statusFor(run, p));
    }
    stateChanged();
  };
  run.onUpdate = throttle(refresh, 150);
  // Results first: a study that ends brings its summary into view, unless the user scrolled
  // away meanwhile (then the page stays where they put it; `scrollAtStart` above).
  const { status } = await run.start();
  run.onUpdate.cancel();
  refresh();
  if (current === run) {
    const p = run.lastProgress;
    if (run.lastSnapshot) run.onReport();
    else $("result-status").textContent = statusFor(run, p);
    lastStats = { status, wall_ms: run.endedAt - run.startedAt, evaluations: p?.evaluations ?? 0, jobs: run.jobsCompleted };
    announce(statusFor(run, p));
    const unmoved = () => current === run && Math.abs(window.scrollY - scrollAtStart) < 2;
    if (status === "done" && unmoved()) {
      // The set-up is re-enabled two frames after the scroll, when its column, off screen by
      // then, skips rendering: restyling its 269 controls in the scroll's frame, and painting
      // them, made that frame about 15 ms longer.
      finishing = true;
      try {
        if (await results.revealTop(unmoved)) await afterNextFrame();
      } finally {
        finishing = false;
      }
    }
  }
  setRunning(false);
  results.endReveal();
  stateChanged();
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
  links = new Links({ core, form, notices, getBase: () => lastValid, isBusy: studyBusy, root: $("share") });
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
  driver = new DriverClient({ module });
  driver.ensure();
  progressView = new ProgressView($("progress"));
  results = new Results($("results"), {
    csv: { table3: (r) => core.table3_csv(r), sweep: (r) => core.sweep_csv(r) },
    link: (s) => core.setup_link(s),
    // The form's set-up with the longer search (the form shows it), then a run as Run starts
    // it. When the form still holds the set-up of the study on screen, the longer study also
    // starts from that study's optima (search.starts), so none of them can get worse; the core
    // decides (search_longer_setup). A form the core refuses gets the longer search alone.
    searchLonger: (length) => {
      if (studyBusy() || front?.busy) return;
      const s = getSetup();
      let next = { ...s, search: { ...(s.search ?? {}), length } };
      const report = reportOnScreen();
      if (report) {
        try {
          const longer = core.search_longer_setup(s, report, length);
          next = longer.setup;
          // A study of this very set-up that cannot be continued says why.
          if (longer.note) notices.show("longer", longer.note);
          else notices.clear("longer");
        } catch {
          // The form's own validation shows what is wrong with it.
        }
      }
      setSetup(next);
      startRun();
    },
  });
  quick = new QuickCheck($("quick-body"), { pool, getSetup, getReport: reportOnScreen, canRun: () => !form.error });
  // No empty dashes: the baseline's indexes, static loads and modes are there on load.
  quick.refresh(getSetup());
  ride = new RidePanel($("ride-body"), { pool });
  // A front and a study never share the workers at once: each one's Cancel stops them all.
  front = new FrontPanel($("front-body"), {
    core,
    module,
    pool,
    getSetup,
    setSetup,
    getReport: reportOnScreen,
    quick,
    canRun: () => !form.error,
    onBusy: (busy) => ($("run-study").disabled = busy || Boolean(form.error)),
    stateChanged,
  });
  form.onChange(({ error, info, setup }) => {
    if (!error) front.syncFromSetup(setup);
    stateChanged();
    lastInfo = error ? null : info;
    updateCost();
    if (current?.status !== "running") $("run-study").disabled = Boolean(error);
    if (!error) {
      calibrate();
      quick.refresh(getSetup());
    }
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
  lastReportJson: () => current?.lastSnapshot?.json ?? null,
  progress: () => current?.lastProgress ?? null,
  lastRunError: () => (current?.error ? { ...toWire(current.error), message: current.error.message } : null),
  runStatus: () => (finishing ? "running" : current?.status ?? null),
  lastRunStats: () => lastStats,
  runsStarted: () => runsStarted,
  poolSize: () => pool?.size ?? POOL_SIZE,
  workerCount: () => pool?.workerCount ?? 0,
  poolStats: () => ({ ...pool.stats }),
  injectFault: (mode, times = 1) => (mode === "stall-driver" ? driver.stallNext() : pool.injectFault(mode, times)),
  budgets,
  killWorker: () => pool.killWorker(),
  wasmMemory: async () => ({
    main: mainMemory?.buffer.byteLength ?? 0,
    driver: await driver.call("memory", {}, { step: "reading the driver's memory size", budgetMs: budgets.completeJobMs }),
    workers: await pool.memory(),
  }),
  weightPresets: () => presets.list(),
  front: () => front?.state() ?? null,
};

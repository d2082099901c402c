// The trade-off front of two indexes (src/front.rs: an ε-constraint sweep over the study's
// swarm): pick the indexes and the number of points, compute it, see it as a scatter with the
// baseline (and, when a study of the same set-up is on screen, its equal and expert optima
// and its single-index optima e0), hover a point for its indexes, click it for its allocation,
// send that allocation to the quick check, download the front as CSV.
//
// The work runs as the study's does: the core's front driver lives in a driver worker of its
// own (driver.js, driver-worker.js) and hands out batches of positions, the pool's workers
// rate them (pool.js, worker.js), and this thread only carries messages and draws. Every step
// has a time budget (budgets.js); Cancel stops the workers at once.
//
// The front's settings live in the set-up (`setup.front`), so a share link or a project file
// carries them; the points do not travel: the core computes the same front, bit for bit, from
// the same set-up in any browser.
import { allocationTable, drawAllocationBars } from "./allocation.js";
import { budgets } from "./budgets.js";
import { ALLOC_COLORS, Chart, axes, line, xSeries } from "./charts.js";
import { DriverRun, jobSize } from "./driver-run.js";
import { DriverClient } from "./driver.js";
import { downloadBlob, h, replaceChildren } from "./dom.js";
import { BudgetExceeded, describe, InputProblem } from "./errors.js";
import { fmt, fmtCount, fmtDuration, INDEX_NAMES, INDEX_SHORT, INDEX_UNITS } from "./format.js";

/** How close (px) the pointer must come to a point of the front to hover or pick it. */
const PICK_PX = 24;
const FRONT_COLOR = "#0f766e";
const E0_COLOR = "#7c3aed";
const PICK_COLOR = "#be185d";

const unitText = (j) => (INDEX_UNITS[j] === "–" ? "" : ` ${INDEX_UNITS[j]}`);
/** What the front depends on besides its own settings: a study of the same key is comparable. */
const modelKey = (s) => JSON.stringify([s.vehicle, s.conditions, s.constraints, s.design, s.duty ?? null, s.extra ?? null]);

/** One computation of a front: the driver's batches out to the pool, the ratings back. */
class FrontRun extends DriverRun {
  constructor({ driver, pool, setup, key }) {
    super({
      driver,
      pool,
      setup,
      // As the study's jobs: a generation in about workers / 2 batches (driver-run.js says why).
      chunk: jobSize(setup.pso.particles, pool.size),
      protocol: {
        noun: "front",
        calls: { start: "front_start", cancel: "front_cancel", snapshot: "front_snapshot", complete: "front_complete" },
        startStep: "starting the front (validation and the baseline evaluation)",
        snapshotStep: "building the front's report",
        items: (reply) => reply.batches,
        // The front grows when a search ends: fetch it then, so the chart fills in as it runs.
        reportKey: (progress) => `${progress.phase}|${progress.searches_done}`,
        run: (batch) => {
          const n = batch.positions.length;
          return pool.front(batch.positions, setup, key, { step: `rating ${n} design${n === 1 ? "" : "s"} for search ${batch.run + 1} of the front`, budgetMs: budgets.jobMs + budgets.perAllocationMs * n });
        },
        completion: (batch, output) => [{ id: batch.id, ratings: output }, `handing ratings for search ${batch.run + 1} to the front's driver`],
      },
    });
  }
}

export class FrontPanel {
  #core;
  #defaults;
  #minPoints;
  #maxPoints;
  #pool;
  #driver;
  #getSetup;
  #setSetup;
  #getReport;
  #quick;
  #canRun;
  #onBusy;
  #stateChanged;
  #run = null;
  #runs = 0;
  #studyRunning = false;
  #el = {};
  #chart = null;
  #ksChart = null;
  #csChart = null;
  /** The shown front: {report, csv, setup}; null before the first. */
  #shown = null;
  #picked = null;

  /**
   * @param {HTMLElement} root
   * @param {{core: object, module: WebAssembly.Module, pool: import("./pool.js").WorkerPool,
   *   getSetup: () => object, setSetup: (s: object) => void, getReport: () => object|null,
   *   quick: import("./quick.js").QuickCheck, canRun: () => boolean,
   *   onBusy: (busy: boolean) => void, stateChanged: () => void}} deps
   */
  constructor(root, { core, module, pool, getSetup, setSetup, getReport, quick, canRun, onBusy, stateChanged }) {
    this.#core = core;
    // The core's FrontSettings defaults and range of points (src/front.rs), read once.
    const d = core.front_defaults();
    this.#defaults = d.settings;
    this.#minPoints = d.min_points;
    this.#maxPoints = d.max_points;
    this.#pool = pool;
    this.#driver = new DriverClient({ module });
    this.#getSetup = getSetup;
    this.#setSetup = setSetup;
    this.#getReport = getReport;
    this.#quick = quick;
    this.#canRun = canRun;
    this.#onBusy = onBusy;
    this.#stateChanged = stateChanged;
    const indexSelect = (id) =>
      h(
        "select",
        { id, onchange: () => this.#settingsChanged() },
        INDEX_NAMES.map((name, j) => h("option", { value: String(j + 1) }, name)),
      );
    const el = this.#el;
    el.x = indexSelect("front-x");
    el.y = indexSelect("front-y");
    el.points = h("input", { id: "front-points", type: "number", min: String(this.#minPoints), max: String(this.#maxPoints), step: "1", inputmode: "numeric", oninput: () => this.#settingsChanged(), onchange: () => this.#settingsChanged() });
    el.problem = h("p", { class: "field-error", id: "front-problem", role: "alert", hidden: true });
    el.run = h("button", { type: "button", id: "front-run", class: "primary", onclick: () => this.compute() }, "Compute front");
    el.cancel = h("button", { type: "button", id: "front-cancel", disabled: true, onclick: () => this.cancel() }, "Cancel");
    el.progress = h("progress", { id: "front-progress", max: "1", value: "0", "aria-label": "Progress of the front" });
    el.status = h("p", { class: "note", id: "front-status", "aria-live": "polite" }, "Pick two indexes and compute their trade-off front: every allocation on it is best in one index for what it gives up in the other.");
    el.summary = h("p", { id: "front-summary" });
    el.hover = h("p", { class: "note", id: "front-hover", "aria-live": "polite" }, "Hover a point of the front for its indexes; click it for its allocation.");
    el.pick = h("select", { id: "front-pick", disabled: true, onchange: () => this.#pickPoint(el.pick.value === "" ? null : Number(el.pick.value)) }, h("option", { value: "" }, "– choose a point –"));
    el.csv = h("button", { type: "button", id: "front-csv", disabled: true, onclick: () => this.#downloadCsv() }, "Download CSV");
    el.use = h("button", { type: "button", id: "front-use", disabled: true, onclick: () => this.#useDesign() }, "Use this design");
    el.pointHead = h("h3", { id: "front-point-h" }, "Chosen point");
    el.pointText = h("p", { class: "note", id: "front-point" }, "Click a point of the front (or choose one above) to see its allocation.");
    el.alloc = h("div", { class: "table-wrap" });
    // The charts are made when there is something to draw: a page without a front has no
    // empty chart boxes.
    el.chartBox = h("div", {});
    el.bars = h("div", { class: "chart-grid two" });
    replaceChildren(
      root,
      h(
        "div",
        { class: "front-controls quick-controls" },
        h("div", { class: "field" }, h("label", { for: "front-x" }, "x axis"), el.x),
        h("div", { class: "field" }, h("label", { for: "front-y" }, "y axis"), el.y),
        h("div", { class: "field" }, h("label", { for: "front-points" }, `Points (${this.#minPoints}–${this.#maxPoints})`), el.points),
        el.run,
        el.cancel,
      ),
      el.problem,
      el.progress,
      el.status,
      el.summary,
      el.chartBox,
      el.hover,
      h("div", { class: "front-controls quick-controls" }, h("div", { class: "field" }, h("label", { for: "front-pick" }, "Point"), el.pick), el.use, el.csv),
      el.pointHead,
      el.pointText,
      el.alloc,
      el.bars,
    );
    this.#renderAllocation(null);
    this.syncFromSetup(getSetup());
  }

  /** Whether a front is being computed. */
  get busy() {
    return this.#run?.status === "running";
  }

  /** For tests: {status, runs, progress, report, csv} of the current or last front. */
  state() {
    const r = this.#run;
    return {
      status: r?.status ?? null,
      runs: this.#runs,
      progress: r?.lastProgress ?? null,
      report: this.#shown?.report ?? null,
      csv: this.#shown?.csv ?? null,
      picked: this.#picked,
      error: r?.error ? { ...r.error, message: r.error.message } : null,
      wall_ms: r && r.status !== "running" ? r.endedAt - r.startedAt : null,
      at: (k) => this.#pointOnScreen(k),
    };
  }

  /** Where point k of the front is drawn, in client coordinates (scrolled into view first). */
  #pointOnScreen(k) {
    const u = this.#chart?.plot;
    const report = this.#shown?.report;
    if (!u || !report?.points[k]) return null;
    u.over.scrollIntoView({ block: "center" });
    const box = u.over.getBoundingClientRect();
    const p = report.points[k];
    return { x: box.left + u.valToPos(p.pi[report.x_pi - 1], "x"), y: box.top + u.valToPos(p.pi[report.y_pi - 1], "y") };
  }

  /** A study started or ended: the two never share the workers at once. */
  setStudyRunning(running) {
    this.#studyRunning = running;
    this.#updateButtons();
  }

  /** The set-up changed (a link, a project file, the form): show its front settings. */
  syncFromSetup(setup) {
    const f = { ...this.#defaults, ...(setup.front ?? {}) };
    this.#el.x.value = String(f.x_pi);
    this.#el.y.value = String(f.y_pi);
    this.#el.points.value = String(f.points);
    this.#checkSettings();
  }

  /** The front settings of the controls, over the set-up's own (which keeps its sweep caps). */
  #settings() {
    const base = { ...this.#defaults, ...(this.#getSetup().front ?? {}) };
    const points = Number(this.#el.points.value);
    return { ...base, x_pi: Number(this.#el.x.value), y_pi: Number(this.#el.y.value), points: Number.isInteger(points) ? points : NaN };
  }

  /** The core's verdict on the settings: null, or {field, message}. */
  #checkSettings() {
    const f = this.#settings();
    let problem = null;
    if (!Number.isInteger(f.points) || f.points < this.#minPoints || f.points > this.#maxPoints) problem = `Points: a whole number from ${this.#minPoints} to ${this.#maxPoints}.`;
    else {
      const e = this.#core.validate_setup({ ...this.#getSetup(), front: f });
      if (e && String(e.field).startsWith("front.")) problem = `${e.field === "front.y_pi" ? "y axis" : e.field}: ${e.message}`;
    }
    this.#el.problem.hidden = !problem;
    this.#el.problem.textContent = problem ?? "";
    this.#el.points.setAttribute("aria-invalid", String(Boolean(problem)));
    this.#updateButtons(Boolean(problem));
    return problem;
  }

  #settingsChanged() {
    if (this.#checkSettings()) return;
    // Into the set-up, so the share link and the project file carry them.
    if (!this.#studyRunning && !this.busy) {
      const s = this.#getSetup();
      const f = this.#settings();
      if (JSON.stringify(s.front ?? null) !== JSON.stringify(f)) this.#setSetup({ ...s, front: f });
    }
    this.#stateChanged();
  }

  #updateButtons(problem = !this.#el.problem.hidden) {
    const busy = this.busy;
    this.#el.run.disabled = busy || this.#studyRunning || problem;
    this.#el.cancel.disabled = !busy;
    for (const c of [this.#el.x, this.#el.y, this.#el.points]) c.disabled = busy;
  }

  async compute() {
    if (this.busy || this.#studyRunning) return;
    if (this.#checkSettings()) return;
    if (!this.#canRun()) {
      this.#el.status.textContent = "Fix the set-up first (see the message above the Run button).";
      return;
    }
    const settings = this.#settings();
    let setup = this.#getSetup();
    if (JSON.stringify(setup.front ?? null) !== JSON.stringify(settings)) {
      setup = { ...setup, front: settings };
      this.#setSetup(setup);
    }
    this.#runs += 1;
    const run = new FrontRun({ driver: this.#driver, pool: this.#pool, setup, key: `front-${this.#runs}` });
    this.#run = run;
    this.#shown = null;
    this.#picked = null;
    this.#chart?.clear("Appears when the front is computed.");
    this.#renderAllocation(null);
    this.#el.summary.textContent = "";
    this.#el.csv.disabled = true;
    this.#el.use.disabled = true;
    this.#el.progress.value = 0;
    this.#updateButtons();
    this.#onBusy(true);
    this.#el.status.textContent = `Computing the front of ${INDEX_SHORT[settings.x_pi - 1]} against ${INDEX_SHORT[settings.y_pi - 1]}: the two single-index searches first.`;
    run.onReport = () => {
      if (this.#run !== run || !run.lastSnapshot) return;
      this.#show({ ...run.lastSnapshot, setup });
      this.#stateChanged();
    };
    run.onUpdate = () => {
      if (this.#run !== run) return;
      const p = run.lastProgress;
      if (p) {
        this.#el.progress.value = p.searches ? p.searches_done / p.searches : 0;
        if (run.status === "running") this.#el.status.textContent = `Computing: ${p.searches_done} of ${p.searches} searches done (${p.phase}), ${fmtCount(p.evaluations)} evaluations.`;
      }
      this.#stateChanged();
    };
    const { status } = await run.start();
    if (this.#run !== run) return;
    if (run.lastSnapshot) run.onReport();
    this.#el.status.textContent = this.#statusText(run, status);
    this.#updateButtons();
    this.#onBusy(false);
    this.#stateChanged();
  }

  cancel() {
    this.#run?.cancel();
  }

  #statusText(run, status) {
    const secs = (run.endedAt - run.startedAt) / 1000;
    const p = run.lastProgress;
    if (status === "done") return `Front computed in ${fmtDuration(secs)} (${fmtCount(p?.evaluations ?? 0)} evaluations on ${this.#pool.size} worker${this.#pool.size === 1 ? "" : "s"}).`;
    if (status === "cancelled") return `Cancelled after ${fmtDuration(secs)}; the points found so far are shown.`;
    const e = run.error;
    if (e instanceof BudgetExceeded) return `The front stopped: ${e.message}. The core did not return in time, so the page stopped waiting rather than freeze; the points found so far are shown.`;
    if (e instanceof InputProblem) return `The front stopped: ${e.field}: ${e.message}.`;
    return `The front stopped: ${describe(e)}.`;
  }

  /** The study on screen, when it is of the same model as the front (else its optima would mislead). */
  #study(setup) {
    const r = this.#getReport();
    return r && modelKey(r.setup) === modelKey(setup) ? r : null;
  }

  #show(shown) {
    this.#shown = shown;
    const { report } = shown;
    const [x, y] = [report.x_pi - 1, report.y_pi - 1];
    const n = report.points.length;
    this.#el.summary.textContent = n
      ? `${n} point${n === 1 ? "" : "s"} on the front of ${INDEX_NAMES[x]} against ${INDEX_NAMES[y]}${report.complete ? "" : " (so far)"}. Hypervolume against the baseline: ${fmt(report.hypervolume)} (${INDEX_UNITS[x]} × ${INDEX_UNITS[y]}); the larger, the more the front improves on the baseline in both.`
      : "No feasible point found yet.";
    this.#el.csv.disabled = n === 0;
    const keep = this.#picked !== null && this.#picked < n ? this.#picked : null;
    replaceChildren(this.#el.pick, h("option", { value: "" }, "– choose a point –"), report.points.map((p, k) => h("option", { value: String(k) }, `${k + 1}: ${INDEX_SHORT[x]} ${fmt(p.pi[x])}, ${INDEX_SHORT[y]} ${fmt(p.pi[y])}`)));
    this.#el.pick.disabled = n === 0;
    this.#draw();
    this.#pickPoint(keep);
  }

  /** The scatter: the front as a line of points, the reference points as single markers. */
  #draw() {
    const { report, setup } = this.#shown;
    const [x, y] = [report.x_pi - 1, report.y_pi - 1];
    const study = this.#study(setup);
    const marks = [["baseline", ALLOC_COLORS.baseline, [report.baseline_pi]]];
    if (study?.equal) marks.push(["equal weights", ALLOC_COLORS.equal, [study.equal.pi]]);
    if (study?.expert) marks.push(["expert weights", ALLOC_COLORS.expert, [study.expert.pi]]);
    const e0 = [study?.singles?.[x], study?.singles?.[y]].filter(Boolean).map((o) => o.pi);
    if (e0.length) marks.push([`e0 (${INDEX_SHORT[x]}, ${INDEX_SHORT[y]} optima)`, E0_COLOR, e0]);
    const picked = this.#picked === null ? [] : [report.points[this.#picked].pi];
    const groups = [["front", FRONT_COLOR, report.points.map((p) => p.pi)], ...marks, ["chosen point", PICK_COLOR, picked]];
    // uPlot's aligned data: one x column, each group's y at its own x's and null elsewhere.
    const rows = [];
    groups.forEach(([, , pis], g) => pis.forEach((pi) => rows.push([pi[x], g, pi[y]])));
    rows.sort((a, b) => a[0] - b[0] || a[1] - b[1]);
    const xs = rows.map((r) => r[0]);
    const data = [xs, ...groups.map((_, g) => rows.map((r) => (r[1] === g ? r[2] : null)))];
    const yUnit = INDEX_UNITS[y] === "–" ? "" : INDEX_UNITS[y];
    const series = [
      xSeries(INDEX_SHORT[x], INDEX_UNITS[x] === "–" ? "" : INDEX_UNITS[x]),
      ...groups.map(([label, color], g) =>
        line(label, color, yUnit, g === 0 ? { spanGaps: true, points: { show: true, size: 6, fill: color } } : { paths: () => null, points: { show: true, size: g === groups.length - 1 ? 13 : 10, fill: color, stroke: color } }),
      ),
    ];
    const key = `${report.x_pi}|${report.y_pi}|${groups.map((g) => g[0]).join("|")}|${xs.length}`;
    this.#chart ??= new Chart(this.#el.chartBox, { title: "Trade-off front", description: "Scatter of the front's points, with the baseline and the study's optima", fileName: "trackride-front", size: "lg", legendLines: 2, onDemand: true });
    this.#chart.draw(
      key,
      {
        series,
        axes: axes(`${INDEX_NAMES[x]}${INDEX_UNITS[x] === "–" ? "" : ` (${INDEX_UNITS[x]})`}`, `${INDEX_NAMES[y]}${yUnit ? ` (${yUnit})` : ""}`),
        cursor: { drag: { x: false, y: false }, points: { show: false } },
        hooks: {
          setCursor: [(u) => this.#hover(u)],
          ready: [(u) => u.over.addEventListener("click", () => this.#clickAt(u))],
        },
      },
      data,
    );
  }

  /** The front point nearest the cursor (within PICK_PX), or null. */
  #nearest(u) {
    const report = this.#shown?.report;
    if (!report || u.cursor.left == null || u.cursor.left < 0) return null;
    const [x, y] = [report.x_pi - 1, report.y_pi - 1];
    let best = null;
    let bestD = PICK_PX;
    report.points.forEach((p, k) => {
      const d = Math.hypot(u.valToPos(p.pi[x], "x") - u.cursor.left, u.valToPos(p.pi[y], "y") - u.cursor.top);
      if (d <= bestD) {
        bestD = d;
        best = k;
      }
    });
    return best;
  }

  #pointText(k) {
    const p = this.#shown.report.points[k];
    return `Point ${k + 1} of ${this.#shown.report.points.length}: ${p.pi.map((v, j) => `${INDEX_SHORT[j]} ${fmt(v)}${unitText(j)}`).join(", ")}.`;
  }

  #hover(u) {
    const k = this.#nearest(u);
    const tag = k === null ? "" : String(k);
    if (tag === this.#el.hover.dataset.point) return;
    this.#el.hover.dataset.point = tag;
    this.#el.hover.textContent = k === null ? "Hover a point of the front for its indexes; click it for its allocation." : this.#pointText(k);
  }

  #clickAt(u) {
    const k = this.#nearest(u);
    if (k !== null) this.#pickPoint(k);
  }

  #pickPoint(k) {
    const changed = k !== this.#picked;
    this.#picked = k;
    this.#el.pick.value = k === null ? "" : String(k);
    this.#el.use.disabled = k === null;
    this.#renderAllocation(k);
    if (changed && this.#shown) this.#draw();
    this.#stateChanged();
  }

  #renderAllocation(k) {
    const point = k === null || !this.#shown ? null : this.#shown.report.points[k];
    const setup = this.#shown?.setup ?? this.#getSetup();
    const wheels = point ? point.ks.length : setup.vehicle.wheels.length;
    const baseline = { ks: Array(wheels).fill(setup.design.baseline_ks_n_per_m), cs: Array(wheels).fill(setup.design.baseline_cs_ns_per_m) };
    this.#el.pointHead.textContent = point ? `Point ${k + 1}: its allocation` : "Chosen point";
    this.#el.pointText.textContent = point ? this.#pointText(k) : "Click a point of the front (or choose one above) to see its allocation.";
    const columns = [
      { label: "baseline", alloc: point ? baseline : null },
      { label: `point ${point ? k + 1 : ""}`.trim(), alloc: point ? { ks: point.ks, cs: point.cs } : null },
    ];
    replaceChildren(this.#el.alloc, allocationTable({ id: "front-alloc-table", caption: "Stiffness and damping per wheel of the chosen point and the baseline", vehicle: setup.vehicle, wheels, columns }));
    if (point) {
      this.#ksChart ??= new Chart(this.#el.bars, { title: "ks per wheel: chosen point and baseline", description: "Bar chart of ks per wheel for the baseline and the chosen point of the front", fileName: "trackride-front-ks", size: "sm", legendLines: 2, onDemand: true });
      this.#csChart ??= new Chart(this.#el.bars, { title: "cs per wheel: chosen point and baseline", description: "Bar chart of cs per wheel for the baseline and the chosen point of the front", fileName: "trackride-front-cs", size: "sm", legendLines: 2, onDemand: true });
      drawAllocationBars(this.#ksChart, this.#csChart, [
        { label: "baseline", color: ALLOC_COLORS.baseline, alloc: baseline },
        { label: `point ${k + 1}`, color: PICK_COLOR, alloc: columns[1].alloc },
      ]);
    } else {
      for (const c of [this.#ksChart, this.#csChart]) c?.clear("Appears when a point is chosen.");
    }
  }

  #useDesign() {
    const k = this.#picked;
    if (k === null || !this.#shown) return;
    const p = this.#shown.report.points[k];
    this.#quick.useDesign({ label: `point ${k + 1} of the ${INDEX_SHORT[this.#shown.report.x_pi - 1]}–${INDEX_SHORT[this.#shown.report.y_pi - 1]} front`, setup: this.#shown.setup, allocation: { ks_n_per_m: p.ks, cs_ns_per_m: p.cs } });
    this.#el.status.textContent = `Point ${k + 1} sent to the quick check.`;
    document.getElementById("quick")?.scrollIntoView?.({ block: "nearest" });
  }

  #downloadCsv() {
    if (!this.#shown?.csv) return;
    const r = this.#shown.report;
    downloadBlob(new Blob([this.#shown.csv], { type: "text/csv" }), `trackride-front-PI${r.x_pi}-PI${r.y_pi}.csv`);
  }
}

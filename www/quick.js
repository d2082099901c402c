// Quick check: the indexes, static loads and modes of one allocation (the set-up's baseline,
// or an optimum of the last study), computed by the core's simulate() in a worker so the page
// stays responsive even for a time-domain run. The run has a time budget (budgets.js): past
// it the worker is stopped and the check says so; the last output shown stays.
//
// The steady-state check of the baseline runs by itself on load and whenever what it depends
// on changes (vehicle, road and speed, design box, constraints), so the page never shows an
// empty check; a time-domain check, or one of an optimum, runs only when asked.
import { budgets } from "./budgets.js";
import { h, replaceChildren } from "./dom.js";
import { BudgetExceeded, describe } from "./errors.js";
import { fmt, fmtFixed, INDEX_NAMES, INDEX_UNITS } from "./format.js";
import { rideRows } from "./ride.js";

/** Modes the check lists (the results' mode table lists them all after a study). */
const MODES_SHOWN = 6;
/** Wheels per row of the static-load table (keeps it narrow enough to sit beside the indexes). */
const LOADS_PER_ROW = 4;

export class QuickCheck {
  #pool;
  #getSetup;
  #getReport;
  #which;
  #method;
  #button;
  #out;
  #status;
  #busy = false;
  /** A run asked for while one was in flight: it runs as soon as that one ends. */
  #again = false;
  /** What the shown baseline check was computed for (refresh skips an unchanged set-up). */
  #shownKey = null;
  /** The design `useDesign` sent, or null. */
  #design = null;

  /**
   * @param {HTMLElement} root
   * @param {{pool: import("./pool.js").WorkerPool, getSetup: () => object, getReport: () => object|null, canRun: () => boolean}} deps
   */
  constructor(root, { pool, getSetup, getReport, canRun }) {
    this.#pool = pool;
    this.#getSetup = getSetup;
    this.#getReport = getReport;
    this.canRun = canRun;
    this.#which = h(
      "select",
      { id: "quick-alloc" },
      h("option", { value: "baseline" }, "baseline of the current set-up"),
      h("option", { value: "equal", disabled: true }, "equal-weights optimum (last study)"),
      h("option", { value: "expert", disabled: true }, "expert-weights optimum (last study)"),
      h("option", { value: "design", disabled: true, hidden: true }, "design from the trade-off front"),
    );
    this.#method = h(
      "select",
      { id: "quick-method" },
      h("option", { value: "steady" }, "steady state (fast)"),
      h("option", { value: "time" }, "time domain (reference)"),
    );
    this.#button = h("button", { type: "button", id: "quick-run", onclick: () => this.run() }, "Simulate");
    this.#status = h("p", { class: "note", id: "quick-status", "aria-live": "polite" }, "Indexes of one allocation, without optimising.");
    this.#out = h("div", { class: "quick-out", id: "quick-out" });
    this.#renderOutput(null);
    replaceChildren(
      root,
      h(
        "div",
        { class: "quick-controls" },
        h("div", { class: "field" }, h("label", { for: "quick-alloc" }, "Allocation"), this.#which),
        h("div", { class: "field" }, h("label", { for: "quick-method" }, "Evaluator"), this.#method),
        this.#button,
      ),
      this.#status,
      this.#out,
    );
  }

  /**
   * Checks a design picked elsewhere (a point of the trade-off front): `{label, setup,
   * allocation}`, the allocation under the set-up it was found for. Selects it and runs.
   */
  useDesign(design) {
    this.#design = design;
    const opt = this.#which.querySelector('option[value="design"]');
    opt.textContent = design.label;
    opt.disabled = false;
    opt.hidden = false;
    this.#which.value = "design";
    this.run();
  }

  /** Enables the optimum choices once a study has them. */
  setReport(report) {
    for (const opt of this.#which.options) {
      if (opt.value !== "baseline" && opt.value !== "design") opt.disabled = !report?.[opt.value];
    }
    if (this.#which.selectedOptions[0]?.disabled) this.#which.value = "baseline";
  }

  /**
   * The set-up changed (or the page loaded): re-runs the steady baseline check when the inputs
   * it depends on changed. A time-domain or optimum check on screen is marked out of date
   * instead, since those are the user's to re-run.
   */
  refresh(setup) {
    const key = JSON.stringify([setup.vehicle, setup.conditions, setup.constraints, setup.design]);
    if (key === this.#shownKey) return;
    if (this.#which.value === "baseline" && this.#method.value === "steady") {
      this.#shownKey = key;
      this.run();
    } else if (this.#shownKey !== null) {
      this.#status.textContent = "The set-up changed since this check: press Simulate to update it.";
    }
  }

  async run() {
    if (this.#busy) {
      this.#again = true;
      return;
    }
    let setup = this.#getSetup();
    let allocation = null;
    const which = this.#which.value;
    if (which === "design") {
      if (!this.#design) return;
      setup = this.#design.setup;
      allocation = this.#design.allocation;
    } else if (which !== "baseline") {
      const report = this.#getReport();
      const o = report?.[which];
      if (!o) return;
      // An optimum belongs to the set-up it was found for, not to later edits of the form.
      setup = report.setup;
      allocation = { ks_n_per_m: o.ks, cs_ns_per_m: o.cs };
    } else if (!this.canRun()) {
      this.#status.textContent = "Fix the set-up first (see the message above the Run button).";
      return;
    }
    this.#busy = true;
    this.#button.disabled = true;
    this.#status.textContent = "Simulating…";
    const t0 = performance.now();
    const label = this.#which.selectedOptions[0].textContent;
    const time = this.#method.value === "time";
    const step = `the ${time ? "time-domain" : "steady-state"} simulation of the ${label}`;
    try {
      const { output } = await this.#pool.simulate(setup, allocation, this.#method.value, { step, budgetMs: time ? budgets.simulationMs : budgets.steadyCheckMs });
      const ms = performance.now() - t0;
      this.#renderOutput(output);
      if (which === "baseline") this.#shownKey = JSON.stringify([setup.vehicle, setup.conditions, setup.constraints, setup.design]);
      this.#status.textContent = `${label}, ${output.method === "time" ? "time domain" : "steady state"}: ${fmtFixed(ms, 0)} ms in a worker.`;
    } catch (e) {
      this.#status.textContent =
        e instanceof BudgetExceeded
          ? `Timed out: ${e.message}. The core did not return in time for this set-up; the page stopped waiting rather than freeze.`
          : `Simulation failed: ${describe(e)}`;
    } finally {
      this.#busy = false;
      this.#button.disabled = false;
    }
    if (this.#again) {
      this.#again = false;
      this.run();
    }
  }

  #renderOutput(r) {
    const ix = r?.indexes;
    const rows = INDEX_NAMES.map((name, j) => h("tr", {}, h("th", { scope: "row" }, name), h("td", { class: "num" }, ix ? fmt(ix.pi[j]) : "–"), h("td", {}, INDEX_UNITS[j])));
    rows.push(
      h("tr", {}, h("th", { scope: "row" }, "body-centre RMS acceleration"), h("td", { class: "num" }, ix ? fmt(ix.cg_acc_rms) : "–"), h("td", {}, "m/s²")),
      h("tr", {}, h("th", { scope: "row" }, "constraint violation"), h("td", { class: "num" }, ix ? fmt(ix.violation) : "–"), h("td", {}, "m")),
      h("tr", {}, h("th", { scope: "row" }, "travel-limit hits (all wheels)"), h("td", { class: "num" }, ix ? String(ix.limit_hits.reduce((a, b) => a + b, 0)) : "–"), h("td", {}, "")),
    );
    rows.push(...rideRows(r?.ride ?? null, r?.comfort_label ?? ""));
    const loads = h("tbody");
    const wheels = r ? r.static_load.length : 12;
    for (let i = 0; i < wheels; i += LOADS_PER_ROW) {
      const idx = Array.from({ length: Math.min(LOADS_PER_ROW, wheels - i) }, (_, k) => i + k);
      loads.append(
        h("tr", {}, h("th", { scope: "row" }, "wheel"), idx.map((k) => h("th", { scope: "col" }, String(k + 1)))),
        h("tr", {}, h("th", { scope: "row" }, "kN"), idx.map((k) => h("td", { class: "num" }, r ? fmt(r.static_load[k] / 1e3) : "–"))),
      );
    }
    const modes = h("tbody");
    const shown = r ? r.modes.slice(0, MODES_SHOWN) : Array(MODES_SHOWN).fill(null);
    shown.forEach((m, i) => {
      modes.append(h("tr", {}, h("th", { scope: "row" }, String(i + 1)), h("td", {}, m ? m.label : "–"), h("td", { class: "num" }, m ? fmtFixed(m.freq_hz, 3) : "–"), h("td", { class: "num" }, m ? fmtFixed(m.damping_ratio, 3) : "–")));
    });
    replaceChildren(
      this.#out,
      h("div", { class: "quick-part" }, h("table", { class: "data compact", id: "quick-table" }, h("caption", { class: "sr-only" }, "Indexes of the simulated allocation"), h("tbody", {}, rows))),
      h(
        "div",
        { class: "quick-part" },
        h("h3", { class: "mini" }, "Static wheel loads"),
        h("table", { class: "data compact loads", id: "quick-loads" }, h("caption", { class: "sr-only" }, "Static load per wheel (kN)"), loads),
        h("h3", { class: "mini" }, `Lowest modes${r ? ` (${MODES_SHOWN} of ${r.modes.length})` : ""}`),
        h(
          "table",
          { class: "data compact", id: "quick-modes" },
          h("caption", { class: "sr-only" }, "Lowest natural frequencies and damping ratios"),
          h("thead", {}, h("tr", {}, ["mode", "shape", "f (Hz)", "ζ"].map((x) => h("th", { scope: "col" }, x)))),
          modes,
        ),
      ),
    );
  }
}

// The study's results, drawn as the paper draws them: Table 3, e0, the optimised allocation,
// convergence (Figure 13), response histories (Figure 14 a–e), road input (Figure 1), the
// spectrum of z̈_1 (Figure 5b), the modes, and the speed sweep (Figures 8–11).
//
// Layout: first a summary that fits one screen (#res-top): the recommended allocation (equal
// or expert weights, the user's toggle), its column of Table 3, the certificate of its search
// and a button that copies a link to the study's set-up. Below it, every detailed section sits
// in one grid (#results-more, class "result-grid"): a `section.result` takes one grid cell, a
// `section.result.span-all` a whole row. New result views append their own sections there
// (through `addSection`, or directly into #results-more with the same classes).
//
// Every number comes from the core's StudyReport. render(report) may be called as often as
// the report grows; each part redraws only when its own inputs changed, and chart work goes
// through a TaskQueue, one piece per frame, so streaming results never block the page.
// The skeleton (tables with placeholder cells, fixed-height chart boxes) is built up front.
import { ALLOC_COLORS, Chart, HISTORY, RESTART_COLORS, RUN_COLORS, axes, line, xSeries } from "./charts.js";
import { allocationTable, drawAllocationBar } from "./allocation.js";
import { afterNextFrame, downloadBlob, h, replaceChildren, TaskQueue } from "./dom.js";
import { conditionText, DutyResults } from "./duty-results.js";
import { EXTRA_INDEXES, fmt, fmtCount, fmtFixed, INDEX_NAMES, INDEX_SHORT, INDEX_UNITS, table3Rows, table3Tsv, TABLE3_COLUMNS } from "./format.js";
import { SEARCH_LENGTH_MAX } from "./setup/pso.js";

const ALLOCS = ["baseline", "equal", "expert"];
const ALLOC_LABEL = { baseline: "baseline", equal: "equal weights", expert: "expert weights" };
const ROADS = ["paved", "gobi", "rough", "gravel"];
const RUNS = ["PI1", "PI2", "PI3", "PI4", "PI5", "equal", "expert"];
/** The sweep's extra series on a duty cycle: the largest-share condition's own optimum. */
const SINGLE_COLOR = "#15803d";
const RUN_LABEL = [...INDEX_NAMES.map((n) => `${n} (e0)`), "equal weights (U)", "expert weights (U)"];

/**
 * Restarts further apart than this (in %) earn a warning: the search may have missed the
 * optimum. The core's SPREAD_WARNING_PERCENT (src/study/report.rs), which sets `agrees`.
 */
export const SPREAD_WARNING_PERCENT = 0.5;

const RESPONSE_SIGNALS = [
  ["acc1_m_per_s2", "a", "Body acceleration above wheel 1, z̈₁", "z̈₁ (m/s²)", "m/s²"],
  ["disp1_m", "b", "Dynamic displacement of wheel 1, xt₁ − z₁", "displacement (m)", "m"],
  ["relvel1_m_per_s", "c", "Relative velocity at wheel 1, ẋt₁ − ż₁", "relative velocity (m/s)", "m/s"],
  ["pitch_acc_rad_per_s2", "d", "Pitch angular acceleration, θ̈", "θ̈ (rad/s²)", "rad/s²"],
  ["fd1_n", "e", "Dynamic tyre load of wheel 1, Fd₁", "Fd₁ (N)", "N"],
];

const finite = (v) => (Number.isFinite(v) ? v : null);
/** "driver acceleration, m/s²": an index's name without its PI number, with its unit (if any). */
const nameWithUnit = (j) => `${INDEX_NAMES[j].split(" ").slice(1).join(" ")}${INDEX_UNITS[j] === "–" ? " (dimensionless)" : `, ${INDEX_UNITS[j]}`}`;
const dash = "–";

/**
 * What a certificate warns about, or null when the restarts agree: a restart that ended
 * infeasible, or restarts more than SPREAD_WARNING_PERCENT apart.
 */
export function certWarning(c) {
  if (!c) return null;
  if (c.restart_feasible.some((f) => !f)) return "a restart ended infeasible: this optimum may be missed";
  if (c.spread_percent > SPREAD_WARNING_PERCENT) return `the restarts disagree by more than ${SPREAD_WARNING_PERCENT} %: this optimum may be missed`;
  return null;
}

/** The polish's share of a certificate, in words. */
function polishText(c) {
  if (c.polish_evaluations === 0) return "no polish";
  const gain = c.polish_improved ? `improved −${fmtFixed(c.polish_gain_percent, 3)} %` : "no gain";
  // A fused optimum the study polished further with the budget it left (docs/MODEL.md §7).
  return c.continued_from == null ? gain : `${gain}, continued with the budget left from ${fmtFixed(c.continued_from, 5)}`;
}

export class Results {
  #queue = new TaskQueue();
  /** Result blocks [`Results.revealTop`] renders whether on screen or not. */
  #rendered = [];
  #seen = {};
  #report = null;
  #charts = {};
  #el = {};
  #csv;
  #link;
  #searchLonger;
  #running = false;
  /** Which fused optimum the summary recommends: "equal" or "expert". */
  #choice = "equal";
  /** The duty-cycle section (duty-results.js). */
  #duty;

  /**
   * @param {HTMLElement} root the #results section; its sub-sections are filled here.
   * @param {{csv: {table3: (report) => string|null, sweep: (report) => string|null},
   *   link: (setup) => string}} deps the core's CSV writers (table3_csv, sweep_csv), for the
   *   download buttons, and its share-link writer (setup_link: the fragment after "#").
   */
  /**
   * `searchLonger(length)` runs the study again with `search.length` = `length`: the offer a
   * warning in the certificates makes (null: no such offer).
   */
  constructor(root, { csv, link, searchLonger = null }) {
    this.root = root;
    this.#csv = csv;
    this.#link = link;
    this.#searchLonger = searchLonger;
    this.#build();
  }

  /** Clears everything for a new run of `setup` (sizes the tables to its wheels). */
  reset(setup) {
    this.#queue.clear();
    this.endReveal();
    this.#seen = {};
    this.#report = null;
    this.#el.status.textContent = "Running…";
    this.#el.sweepCsv.disabled = true;
    this.#el.linkBox.hidden = true;
    this.#el.linkStatus.textContent = "";
    const wheels = setup.vehicle.wheels.length;
    this.#renderTop(null, wheels);
    this.#renderE0(null);
    this.#renderCertificates(null);
    this.#renderTable3(null);
    this.#renderAllocationTable(null, wheels);
    this.#renderModes(null, wheels + 3);
    for (const c of Object.values(this.#charts)) c.clear();
    this.#buildSweep(setup.study.sweep);
    this.#duty.reset(setup);
  }

  /** The last report rendered. */
  get report() {
    return this.#report;
  }

  /** The summary at the top of the results (recommended allocation, Table 3 column, certificate, link). */
  get top() {
    return this.#el.top;
  }

  /**
   * Brings the summary to the top of the window at a study's end without one long frame. Off
   * screen, the result blocks skip layout (`content-visibility: auto`), so a plain scroll lays
   * out every block it brings near the window in the frame it draws: with the set-up's restyle,
   * one frame of 50–60 ms on a 2-core machine. Here the blocks the scroll will bring within
   * reach (1.5 windows below the summary's top: Chromium renders such blocks half a window
   * beyond the view) are rendered first, one per frame, and then the page scrolls. Before each
   * step `stillWanted()` is asked (the user may scroll meanwhile: the page then stays put).
   * Resolves true after the frame that drew the scrolled page, false if it did not scroll.
   */
  async revealTop(stillWanted) {
    const reach = () => this.#el.top.getBoundingClientRect().top + 1.5 * window.innerHeight;
    for (const block of this.#el.more.querySelectorAll(".result")) {
      if (!stillWanted()) return false;
      if (block.hidden || !block.offsetParent) continue;
      if (block.getBoundingClientRect().top > reach()) break;
      block.classList.add("rendered");
      this.#rendered.push(block);
      await afterNextFrame();
    }
    if (!stillWanted()) return false;
    this.#el.top.scrollIntoView({ block: "start" });
    await afterNextFrame();
    return true;
  }

  /** Lets the blocks [`revealTop`] rendered skip rendering again once they are off screen. */
  endReveal() {
    for (const block of this.#rendered) block.classList.remove("rendered");
    this.#rendered = [];
  }

  /**
   * Adds a detailed section to the results grid and returns it: `span: "all"` gives it a whole
   * row, otherwise it takes one cell. `before` (a section id) places it ahead of that section.
   */
  addSection(id, title, { span = null, before = null } = {}, ...content) {
    const hid = `${id}-h`;
    const s = h("section", { id, class: span === "all" ? "result span-all" : "result", "aria-labelledby": hid }, h("h3", { id: hid }, title), ...content);
    const next = before ? this.#el.more.querySelector(`#${before}`) : null;
    if (next) next.before(s);
    else this.#el.more.append(s);
    return s;
  }

  render(report, statusText) {
    this.#report = report;
    if (statusText) this.#el.status.textContent = statusText;
    this.#renderE0(report);
    this.#duty.render(report);
    const sig = (name, value) => {
      if (this.#seen[name] === value) return false;
      this.#seen[name] = value;
      return true;
    };
    const certKey = this.#searches(report)
      .map(({ o }) => {
        const c = o?.certificate;
        return c ? `${c.best}:${c.worst}:${c.search_evaluations}:${c.polish_evaluations}` : "-";
      })
      .join(",");
    if (sig("cert", certKey)) this.#renderCertificates(report);
    if (sig("table3", Boolean(report.table3))) this.#renderTable3(report);
    const haveBoth = Boolean(report.equal && report.expert);
    if (sig("alloc", haveBoth)) {
      this.#renderAllocationTable(report, report.baseline.ks.length);
      // One chart per task, as every chart here: building a plot lays out the page.
      if (haveBoth) for (const key of ["ks", "cs"]) this.#queue.add(`alloc-${key}`, () => this.#drawAllocationChart(report, key));
    }
    if (sig("top", `${haveBoth}:${certKey}`)) this.#renderTop(report, report.baseline.ks.length);
    // A self-check repair re-runs a search and lengthens its history: key on the histories.
    const conv = RUNS.map((_, r) => this.#optimum(report, r));
    const convKey = conv.map((o) => (o ? `${o.history.length}:${o.value}` : "-")).join(",");
    if (sig("conv", convKey) && conv.some(Boolean)) {
      this.#queue.add("conv", () => this.#drawConvergence(report));
      conv.forEach((o, r) => {
        if (o) this.#queue.add(`restarts-${r}`, () => this.#drawRestarts(report, r));
      });
    }
    const respKey = ALLOCS.map((a) => (report.responses[a] ? 1 : 0)).join("");
    if (sig("resp", respKey) && respKey.includes("1")) {
      // One chart per task: a response chart holds thousands of points per series.
      for (const [key, letter] of RESPONSE_SIGNALS) this.#queue.add(`resp-${letter}`, () => this.#drawResponse(report, key, letter));
      this.#queue.add("road", () => this.#drawRoad(report));
      this.#queue.add("psd", () => this.#drawPsd(report));
    }
    const modesKey = `${report.modes.baseline.length}-${Boolean(report.modes.equal)}-${Boolean(report.modes.expert)}`;
    if (sig("modes", modesKey)) this.#renderModes(report, report.baseline.ks.length + 3);
    const sweepLen = report.sweep ? report.sweep.length : -1;
    this.#el.sweepCsv.disabled = !(sweepLen > 0);
    if (sig("sweep", sweepLen) && sweepLen > 0) {
      for (const road of ROADS) this.#queue.add(`sweep-${road}`, () => this.#drawSweep(report, road));
    }
  }

  #optimum(report, r) {
    return r < 5 ? report.singles[r] : r === 5 ? report.equal : report.expert;
  }

  /**
   * Every search of `report` that carries a certificate, in the study's order: the five e0,
   * the extra indexes' e0 (ride metrics the set-up adds), the two fused. `run` is the row's
   * data-run key, `what` how the banner names it.
   */
  #searches(report) {
    const index = (j) => ({ run: RUNS[j], head: INDEX_SHORT[j], sub: `e0: ${INDEX_NAMES[j].split(" ").slice(1).join(" ")}`, what: `e0 of ${INDEX_SHORT[j]}`, o: report?.singles?.[j] });
    const extra = (key, k) => ({ run: key, head: EXTRA_INDEXES[key].short, sub: `e0: ${EXTRA_INDEXES[key].name.split(" ").slice(1).join(" ")}`, what: `e0 of ${EXTRA_INDEXES[key].short}`, o: report?.extra_singles?.[k] });
    const fused = (k) => ({ run: k, head: k, sub: "fused (U)", what: `${k} weights`, o: report?.[k] });
    return [...INDEX_SHORT.map((_, j) => index(j)), ...(report?.extra_indexes ?? []).map(extra), fused("equal"), fused("expert")];
  }

  // --------------------------------------------------------------- skeleton ---

  #section(id, title, span, ...content) {
    return this.addSection(id, title, { span }, ...content);
  }

  #build() {
    this.#el.status = h("p", { id: "result-status", class: "result-status" }, "No study run yet. Results appear here as each stage finishes.");
    this.root.append(this.#el.status);
    this.#buildTop();
    this.#el.more = h("div", { id: "results-more", class: "result-grid" });
    this.root.append(this.#el.more);

    this.#el.e0 = h("div", { class: "table-wrap" });
    this.#el.check = h("p", { class: "note", id: "self-check" });
    this.#section("res-e0", "Single-index optima e0 (the fused objective's reference)", null, this.#el.e0, this.#el.check);

    this.#el.alloc = h("div", { class: "table-wrap" });
    const allocCharts = h("div", { class: "chart-grid two" });
    this.#charts.ks = new Chart(allocCharts, { title: "Suspension stiffness ks per wheel", description: "Bar chart of ks per wheel for baseline, equal and expert", fileName: "trackride-ks", size: "sm", legendLines: 2 });
    this.#charts.cs = new Chart(allocCharts, { title: "Suspension damping cs per wheel", description: "Bar chart of cs per wheel for baseline, equal and expert", fileName: "trackride-cs", size: "sm", legendLines: 2 });
    this.#section("res-alloc", "Optimised allocation: ks and cs per wheel", null, this.#el.alloc, allocCharts);

    this.#el.table3 = h("div", { class: "table-wrap" });
    this.#el.table3Cert = h("div", { class: "note cert-lines", id: "table3-cert" });
    this.#el.copyStatus = h("span", { class: "note", "aria-live": "polite", id: "copy-status" });
    this.#el.copy = h("button", { type: "button", id: "copy-table3", disabled: true, onclick: () => this.#copyTable3() }, "Copy as TSV");
    this.#el.table3Csv = h("button", { type: "button", id: "table3-csv", disabled: true, onclick: () => this.#downloadCsv("table3") }, "Download CSV");
    this.#section(
      "res-table3",
      "Table 3: indexes before and after optimisation",
      "all",
      h("div", { class: "table3-row" }, this.#el.table3, h("div", { class: "table3-side" }, this.#el.table3Cert, h("div", { class: "row-actions" }, this.#el.copy, this.#el.table3Csv, this.#el.copyStatus))),
    );

    this.#el.certs = h("div", { class: "table-wrap" });
    this.#section(
      "res-cert",
      "Search certificates: how far the independent restarts agree",
      "all",
      h(
        "p",
        { class: "note" },
        `Each optimum is the best of several independent swarms (restarts), each polished by a bounded pattern search (PI2 and the fused optima: by linear programs over the wheels' travel peaks, the travel polish). The spread is (worst − best)/best over the restarts; above ${SPREAD_WARNING_PERCENT} %, or with a restart that ended infeasible, the optimum carries a warning: a longer search may find a better one, and the button under the table runs the study again with twice the search length (Search length in the PSO panel).`,
      ),
      this.#el.certs,
    );


    const conv = h("div", {});
    this.#charts.conv = new Chart(conv, {
      title: "Figure 13: convergence of the seven searches",
      description: "Best objective value against iteration for the five single-index searches and the two fused searches, log scale",
      fileName: "trackride-convergence",
      size: "lg",
      legendLines: 3,
    });
    const restarts = h("div", { class: "chart-grid restarts" });
    RUNS.forEach((name, r) => {
      this.#charts[`restarts-${r}`] = new Chart(restarts, {
        title: `Restarts: ${RUN_LABEL[r]}`,
        description: `Best value of each independent restart of the ${RUN_LABEL[r]} search against its own iterations, swarm then polish, log scale`,
        fileName: `trackride-restarts-${name}`,
        size: "sm",
        legendLines: 2,
      });
    });
    this.#section(
      "res-conv",
      "Convergence (Figure 13) and the restarts of each search",
      "all",
      conv,
      h("h4", {}, "Each search's independent restarts"),
      h("p", { class: "note" }, "One line per restart: its best value after each swarm generation, then after each polish step. Lines that end at the same height are restarts that agree. In free mode the PI2 search ranks a design by PI2 + 2 × its excess over the front-wheel rule (docs/MODEL.md §7), so its lines show that penalised value; its e0 is still the best feasible design it rated."),
      restarts,
    );

    const resp = h("div", { class: "chart-grid responses" });
    for (const [, letter, title] of RESPONSE_SIGNALS) {
      this.#charts[`resp-${letter}`] = new Chart(resp, {
        title: `Figure 14${letter}: ${title}`,
        description: `${title} against time for baseline, equal and expert allocations`,
        fileName: `trackride-fig14${letter}`,
        sync: "time",
        legendLines: 2,
      });
    }
    this.#charts.road = new Chart(resp, {
      title: "Figure 1: road input under wheels 1 and 4",
      description: "Road profile height under wheel 1 and wheel 4 against time",
      fileName: "trackride-road",
      sync: "time",
    });
    this.#section(
      "res-resp",
      "Response histories (Figure 14 a–e) and road input (Figure 1)",
      "all",
      h("p", { class: "note" }, "Time-domain simulations over the measuring window. Drag across any chart to zoom all of them; double-click to reset."),
      resp,
    );

    const psd = h("div", {});
    this.#charts.psd = new Chart(psd, {
      title: "Figure 5b: spectrum of z̈₁",
      description: "Power spectral density of the body acceleration above wheel 1 against frequency, with each allocation's peak marked",
      fileName: "trackride-psd",
      legendLines: 2,
    });
    this.#section("res-psd", "Spectrum of the driver's acceleration (Figure 5b)", null, psd);

    this.#el.modes = h("div", { class: "table-wrap" });
    this.#section("res-modes", "Vibration modes", null, this.#el.modes);

    this.#el.sweep = h("div", {});
    this.#el.sweepCsv = h("button", { type: "button", id: "sweep-csv", disabled: true, onclick: () => this.#downloadCsv("sweep") }, "Download sweep CSV");
    this.#section("res-sweep", "Speed sweep on the four GJB roads (Figures 8–11)", "all", h("div", { class: "row-actions" }, this.#el.sweepCsv), this.#el.sweep);
    this.#buildSweep(false);
    this.#duty = new DutyResults(this);

    this.#renderTop(null, 12);
    this.#renderE0(null);
    this.#renderCertificates(null);
    this.#renderTable3(null);
    this.#renderAllocationTable(null, 12);
    this.#renderModes(null, 15);
  }

  // ---------------------------------------------------------------- summary ---

  #buildTop() {
    const radio = (value, label) => {
      const id = `rec-${value}`;
      const input = h("input", { type: "radio", name: "rec-weights", id, value, checked: value === this.#choice });
      input.addEventListener("change", () => {
        if (!input.checked) return;
        this.#choice = value;
        this.#renderTop(this.#report, this.#report ? this.#report.baseline.ks.length : this.#el.topWheels);
      });
      return h("span", { class: "seg" }, input, h("label", { for: id }, label));
    };
    this.#el.topTitle = h("h3", { id: "res-top-h" }, "Recommended allocation");
    this.#el.copyLink = h("button", { type: "button", id: "copy-result-link", class: "primary", disabled: true, onclick: () => this.#copyLink() }, "Copy link to this study");
    this.#el.linkOut = h("input", { type: "text", id: "result-link-out", readonly: true, spellcheck: "false", "aria-label": "Link to this study's set-up" });
    this.#el.linkOut.addEventListener("focus", () => this.#el.linkOut.select());
    this.#el.linkBox = h("div", { class: "field link-box", hidden: true }, this.#el.linkOut);
    this.#el.linkStatus = h("span", { class: "note", id: "result-link-status", "aria-live": "polite" });
    this.#el.banner = h("p", { class: "cert-banner", id: "cert-banner", role: "status", "aria-live": "polite" });
    this.#el.recAlloc = h("div", { class: "table-wrap top-alloc" });
    this.#el.recTable3 = h("div", { class: "table-wrap top-table3" });
    this.#el.recCert = h("div", { class: "top-cert", id: "rec-cert" });
    this.#el.top = h(
      "section",
      { id: "res-top", class: "result-top", "aria-labelledby": "res-top-h", tabindex: "-1" },
      h(
        "div",
        { class: "top-head" },
        this.#el.topTitle,
        h("div", { class: "segmented", role: "radiogroup", "aria-label": "Weights of the recommended allocation" }, radio("equal", "equal weights"), radio("expert", "expert weights")),
        h("div", { class: "top-link" }, this.#el.copyLink, this.#el.linkStatus),
      ),
      this.#el.linkBox,
      this.#el.banner,
      h("div", { class: "top-grid" }, this.#el.recAlloc, h("div", { class: "top-side" }, this.#el.recTable3, this.#el.recCert)),
    );
    this.root.append(this.#el.top);
  }

  /** The summary: the chosen optimum's allocation, its Table 3 column and its certificate. */
  #renderTop(report, wheels) {
    this.#el.topWheels = wheels;
    const k = this.#choice;
    const o = report?.[k] ?? null;
    const ready = Boolean(report?.equal && report?.expert);
    const v = report?.setup?.vehicle;
    const body = h("tbody");
    for (let i = 0; i < wheels; i++) {
      const cell = (x, on) => h("td", { class: "num" }, on && Number.isFinite(x) ? fmt(x / 1e3) : dash);
      body.append(
        h(
          "tr",
          {},
          h("th", { scope: "row" }, String(i + 1)),
          h("td", { class: "side" }, v ? (v.wheels[i].ly_m > 0 ? "left" : "right") : dash),
          cell(o?.ks[i], ready),
          cell(report?.baseline.ks[i], Boolean(report)),
          cell(o?.cs[i], ready),
          cell(report?.baseline.cs[i], Boolean(report)),
        ),
      );
    }
    replaceChildren(
      this.#el.recAlloc,
      h(
        "table",
        { class: "data", id: "rec-alloc" },
        h("caption", {}, `Per wheel, ${ALLOC_LABEL[k]} optimum beside the baseline. ${report?.setup?.design?.mode ? `Allocation mode: ${report.setup.design.mode}.` : ""}`),
        h(
          "thead",
          {},
          h("tr", {}, h("td"), h("td", { class: "side" }), h("th", { scope: "colgroup", colspan: "2" }, "ks (kN/m)"), h("th", { scope: "colgroup", colspan: "2" }, "cs (kN s/m)")),
          h("tr", {}, ["wheel", "side", k, "baseline", k, "baseline"].map((x) => h("th", { scope: "col", class: x === "side" ? "side" : null }, x))),
        ),
        body,
      ),
    );

    // Table 3's columns of this weighting: value, difference, reduction (cells 1–3 or 4–6).
    const t = ready ? report.table3 : null;
    const rows = t ? table3Rows(t) : null;
    const first = k === "equal" ? 1 : 4;
    const t3body = h("tbody");
    INDEX_NAMES.forEach((name, j) => {
      const r = rows?.[j];
      const better = r && t[k][j] < t.initial[j];
      t3body.append(
        h(
          "tr",
          {},
          h("th", { scope: "row" }, INDEX_SHORT[j], h("span", { class: "index-name" }, nameWithUnit(j))),
          h("td", { class: "num" }, r ? r.cells[0] : dash),
          h("td", { class: `num${better ? " best" : ""}`, "data-col": TABLE3_COLUMNS[first] }, r ? r.cells[first] : dash),
          h("td", { class: "num diff", "data-col": TABLE3_COLUMNS[first + 1] }, r ? r.cells[first + 1] : dash),
          h("td", { class: "num", "data-col": TABLE3_COLUMNS[first + 2] }, r ? r.cells[first + 2] : dash),
        ),
      );
    });
    const uBase = k === "equal" ? report?.baseline?.u_equal : report?.baseline?.u_expert;
    replaceChildren(
      this.#el.recTable3,
      h(
        "table",
        { class: "data table3", id: "rec-table3" },
        h("caption", {}, ready ? `Fused objective U: ${fmt(o.u)} at the optimum, ${fmt(uBase)} at the baseline. Reduction = (initial − optimum)/initial.` : "Table 3's column of these weights: filled in when both fused searches finish."),
        h("thead", {}, h("tr", {}, ["index", "initial", k, "difference", "reduction"].map((x) => h("th", { scope: "col", class: x === "difference" ? "diff" : null }, x)))),
        t3body,
      ),
    );

    const c = ready ? o.certificate : null;
    const warn = certWarning(c);
    const item = (label, value, key) => [h("dt", {}, label), h("dd", { "data-cert": key }, value)];
    replaceChildren(
      this.#el.recCert,
      h("h4", {}, `Certificate of the ${ALLOC_LABEL[k]} search`),
      c
        ? h(
            "dl",
            { class: "cert-list" },
            item("restarts", String(c.restarts), "restarts"),
            item("best / worst", `${fmt(c.best)} / ${fmt(c.worst)}`, "best-worst"),
            item("spread", `${fmtFixed(c.spread_percent, 3)} %`, "spread"),
            item("evaluations", `${fmtCount(c.search_evaluations)} swarm + ${fmtCount(c.polish_evaluations)} polish`, "evaluations"),
            item("polish", polishText(c), "polish"),
          )
        : h("p", { class: "note" }, ready ? "This report carries no certificate (written before they existed)." : "Appears when the fused searches finish."),
      warn ? h("p", { class: "cert-warning" }, `⚠ ${warn}`) : c ? h("p", { class: "cert-ok" }, c.restarts > 1 ? `✓ the ${c.restarts} restarts agree within ${SPREAD_WARNING_PERCENT} %` : "one swarm (paper method): no restarts to compare") : null,
    );

    // Every search's certificate counts for the banner: e0 feeds U, so a missed e0 skews this optimum too.
    const searches = report ? this.#searches(report) : [];
    const bad = searches.filter(({ o }) => certWarning(o?.certificate));
    // Always on screen with the same reserved height, so its verdict arriving moves nothing.
    const certs = searches.map(({ o }) => o?.certificate).filter(Boolean);
    const length = report?.setup?.search?.length ?? 1;
    const remedy = report?.setup?.search?.method !== "paper" && length < SEARCH_LENGTH_MAX ? `search ×${Math.min(2 * length, SEARCH_LENGTH_MAX)} longer (the button under the search certificates)` : "raise the particles or iterations and run again (search certificates below)";
    this.#el.banner.classList.toggle("bad", bad.length > 0);
    this.#el.banner.textContent = bad.length
      ? `⚠ ${bad.length} of the searches may have missed their optimum, their restarts ending more than ${SPREAD_WARNING_PERCENT} % apart or infeasible: ${bad.map(({ what }) => what).join(", ")}. Every fused optimum rests on e0: ${remedy}.`
      : certs.length === 0
        ? "Search certificates: each search's independent restarts are compared as it ends."
        : certs.every((c) => c.restarts > 1)
          ? `✓ ${certs.length === searches.length ? "Every search's" : `So far, ${certs.length} searches'`} restarts agree within ${SPREAD_WARNING_PERCENT} %.`
          : `${certs.length} search${certs.length === 1 ? "" : "es"} ran one swarm each (paper method): no restarts to compare.`;
    this.#el.copyLink.disabled = !report?.setup;
  }

  /** Copies a link that carries the study's own set-up: a study run from it gives these numbers. */
  async #copyLink() {
    const setup = this.#report?.setup;
    if (!setup) return;
    let link;
    try {
      link = `${location.href.split("#")[0]}#${this.#link(setup)}`;
    } catch (e) {
      this.#el.linkStatus.textContent = `No link: ${e?.field ?? "setup"}: ${e?.message ?? e}`;
      return;
    }
    this.#el.linkOut.value = link;
    try {
      // A browser that asks the user for clipboard access may never settle the promise (a
      // headless one, a dismissed prompt): after a short wait the box is the answer.
      await Promise.race([navigator.clipboard.writeText(link), new Promise((_, reject) => setTimeout(() => reject(new Error("no answer")), 1500))]);
      this.#el.linkBox.hidden = true;
      this.#el.linkStatus.textContent = `Copied a link to this study's set-up (${link.length} characters).`;
    } catch {
      this.#el.linkBox.hidden = false;
      this.#el.linkOut.focus();
      this.#el.linkStatus.textContent = "The browser did not allow copying: the link is in the box, selected.";
    }
  }

  // ----------------------------------------------------------------- tables ---

  #renderE0(report) {
    // One row per single-index search: its e0, the baseline's value, and its certificate.
    const row = (attrs, head, e0, base, o) => {
      const c = o?.certificate;
      const warn = certWarning(c);
      return h(
        "tr",
        attrs,
        head,
        h("td", { class: "num" }, e0 !== undefined && e0 !== null ? fmt(e0) : o ? fmt(o.value) : dash),
        h("td", { class: "num" }, base !== undefined && base !== null ? fmt(base) : dash),
        h("td", { class: "num" }, o ? `${o.iterations} (${stopText(o.stop_reason)})` : dash),
        h("td", { class: "num" }, o ? String(o.evaluations) : dash),
        h("td", { class: warn ? "num cert-bad" : "num" }, c ? `${fmtFixed(c.spread_percent, 3)} %` : dash, warn ? h("span", { class: "cert-flag", title: warn }, " ⚠") : null),
      );
    };
    const rows = INDEX_NAMES.map((name, j) =>
      row({}, h("th", { scope: "row" }, INDEX_SHORT[j], h("span", { class: "index-name" }, nameWithUnit(j))), report?.e0?.[j], report?.baseline.pi[j], report?.singles?.[j]),
    );
    // Extra indexes (ride metrics the set-up adds) have their own searches, after the five.
    (report?.extra_indexes ?? []).forEach((key, k) => {
      const x = EXTRA_INDEXES[key];
      const ride = report.baseline.ride;
      const base = ride ? (key === "aw" ? ride.aw_m_per_s2 : ride.absorbed_power_w) : null;
      const head = h("th", { scope: "row" }, x.short, h("span", { class: "index-name" }, `e0: ${x.name.split(" ").slice(1).join(" ")} (${x.unit})`));
      rows.push(row({ "data-extra": key }, head, report.e0_extra?.[k], base, report.extra_singles?.[k]));
    });
    replaceChildren(
      this.#el.e0,
      h(
        "table",
        { class: "data", id: "e0-table" },
        h("caption", {}, "e0_j: the best PI_j any allocation reaches alone. Restart spread: how far the independent restarts of that search ended apart (⚠ above " + SPREAD_WARNING_PERCENT + " %)."),
        h("thead", {}, h("tr", {}, ["index", "e0", "baseline", "iterations", "evaluations", "spread"].map((t) => h("th", { scope: "col" }, t)))),
        h("tbody", {}, rows),
      ),
    );
    const bits = [];
    if (report?.baseline?.u_equal !== undefined && report?.baseline?.u_equal !== null) {
      bits.push(`Baseline U: ${fmt(report.baseline.u_equal)} (equal weights), ${fmt(report.baseline.u_expert)} (expert weights).`);
    }
    if (report?.equal) bits.push(`Optimum U: ${fmt(report.equal.u)} (equal), ${fmt(report.expert?.u)} (expert).`);
    for (const r of report?.repairs ?? []) {
      bits.push(`Self-check: the ${r.found_by} optimum beat e0_${r.index} (${fmt(r.beaten_by)} < ${fmt(r.e0_before)}); that search re-ran from the better point${r.e0_after !== undefined && r.e0_after !== null ? `: e0_${r.index} = ${fmt(r.e0_after)}` : ""}.`);
    }
    if (report?.check_passed === true) bits.push("Self-check passed: every fused PI_j ≥ e0_j.");
    if (report?.check_passed === false) bits.push("Self-check FAILED: a fused optimum still beats a single-index optimum.");
    if (report) {
      const w = report.weights_expert;
      bits.push(`Expert weights: ${w.w.map((x) => fmtFixed(x, 3)).join(", ")}${w.normalised ? " (normalised to sum 1)" : ""}.`);
    }
    this.#el.check.textContent = bits.join(" ");
  }

  /** One row per search: its restarts' best and worst, spread, evaluations, polish, verdict. */
  #renderCertificates(report) {
    const body = h("tbody");
    this.#searches(report).forEach(({ run, head, sub, o }) => {
      const c = o?.certificate;
      const warn = certWarning(c);
      const td = (key, text, cls = "num") => h("td", { class: cls, "data-cert": key }, c ? text : dash);
      body.append(
        h(
          "tr",
          { "data-run": run, class: warn ? "cert-bad" : null },
          h("th", { scope: "row" }, head, h("span", { class: "index-name" }, sub)),
          h("td", { class: "num", "data-cert": "value" }, o ? fmt(o.value) : dash),
          td("restarts", c ? String(c.restarts) : ""),
          td("best", c ? fmt(c.best) : ""),
          td("worst", c ? fmt(c.worst) : ""),
          td("spread", c ? `${fmtFixed(c.spread_percent, 3)} %` : ""),
          td("search-evaluations", c ? String(c.search_evaluations) : ""),
          td("polish-evaluations", c ? String(c.polish_evaluations) : ""),
          td("polish", c ? polishText(c) : "", ""),
          h("td", { "data-cert": "verdict" }, c ? (warn ? h("span", { class: "cert-warning", title: `⚠ ${warn}` }, c.restart_feasible.some((f) => !f) ? "⚠ infeasible restart" : `⚠ spread > ${SPREAD_WARNING_PERCENT} %`) : h("span", { class: "cert-ok" }, c.restarts > 1 ? "✓ agree" : "one swarm")) : dash),
        ),
      );
    });
    replaceChildren(
      this.#el.certs,
      h(
        "table",
        { class: "data", id: "cert-table" },
        h("caption", { class: "sr-only" }, "Search certificates"),
        h("thead", {}, h("tr", {}, ["search", "optimum", "restarts", "best", "worst", "spread", "swarm evals", "polish evals", "polish", "verdict"].map((t) => h("th", { scope: "col" }, t)))),
        body,
      ),
      this.#continuedNote(report),
      this.#longerOffer(report),
    );
  }

  /** A continued study (search.starts) says which restart is not independent. */
  #continuedNote(report) {
    const n = report?.setup?.search?.starts?.length ?? 0;
    if (n === 0) return null;
    const which = report.setup.search.method === "paper" ? "its one swarm started" : "the last restart of every search started";
    return h("p", { class: "note", id: "cert-continued" }, `This study continues another: ${which} from that study's ${n} optim${n === 1 ? "um" : "a"} (Starts, PSO panel), so no optimum is worse than there; the other restarts are independent.`);
  }

  /**
   * When a certificate warns: a button that runs the study again with twice the search length
   * (at most ×8), the remedy measured in docs/MODEL.md §7. Disabled while a study runs.
   */
  #longerOffer(report) {
    if (!report) return null;
    const search = report.setup?.search;
    const length = search?.length ?? 1;
    const warns = this.#searches(report).some(({ o }) => certWarning(o?.certificate));
    if (!this.#searchLonger || !warns || search?.method === "paper" || length >= SEARCH_LENGTH_MAX) return null;
    const next = Math.min(2 * length, SEARCH_LENGTH_MAX);
    const button = h("button", { type: "button", id: "search-longer", disabled: this.#running, onclick: () => this.#searchLonger(next) }, `Search again, ×${next} longer`);
    this.#el.longer = button;
    return h(
      "div",
      { class: "row-actions" },
      button,
      h("span", { class: "hint" }, `Sets Search length (PSO panel) to ×${next} and runs the study again: every swarm ${next} times as long, for about ${next} times the time. While the set-up is this study's, every search also starts from this study's optima (Starts, PSO panel), so no optimum can get worse.`),
    );
  }

  /** Whether a study runs: the offer to search longer waits until it ends. */
  setRunning(running) {
    this.#running = running;
    if (this.#el.longer) this.#el.longer.disabled = running;
  }

  #renderTable3(report) {
    const t = report?.table3;
    const rows = t ? table3Rows(t) : INDEX_NAMES.map((name, j) => ({ name, unit: INDEX_UNITS[j], cells: Array(7).fill(dash), best: -1 }));
    const body = h("tbody");
    for (const r of rows) {
      const [short, ...rest] = r.name.split(" ");
      const tr = h("tr", {}, h("th", { scope: "row" }, short, h("span", { class: "index-name" }, rest.join(" "))));
      r.cells.forEach((text, k) => {
        const best = k === r.best;
        tr.append(h("td", { class: `v${best ? " best" : ""}`, "data-col": TABLE3_COLUMNS[k] }, h("span", { class: "num" }, text), best ? h("span", { class: "sr-only" }, " (best)") : null));
      });
      tr.append(h("td", { class: "unit" }, r.unit));
      body.append(tr);
    }
    replaceChildren(
      this.#el.table3,
      h(
        "table",
        { class: "data table3", id: "table3" },
        // The same caption before and after: a caption that changed length would move the page.
        h("caption", {}, "Lower is better for every index; the best of initial, equal and expert is highlighted. Reduction = (initial − optimum)/initial. Filled in when both fused searches finish."),
        h(
          "thead",
          {},
          h("tr", {}, h("td"), h("td"), h("th", { scope: "colgroup", colspan: "3" }, "equal weights"), h("th", { scope: "colgroup", colspan: "3" }, "expert weights"), h("td")),
          h("tr", {}, ["index", "initial", "value", "difference", "reduction", "value", "difference", "reduction", "unit"].map((x) => h("th", { scope: "col" }, x))),
        ),
        body,
      ),
    );
    // The certificate of both fused searches, right under the table they fill (two lines are
    // always reserved, so the section keeps its height when they arrive).
    replaceChildren(
      this.#el.table3Cert,
      ["equal", "expert"].map((k) => {
        const c = t ? report[k]?.certificate : null;
        const warn = certWarning(c);
        return h(
          "p",
          { class: "cert-line" },
          `${ALLOC_LABEL[k]} search: `,
          c ? `${c.restarts} restart${c.restarts === 1 ? "" : "s"}, spread ${fmtFixed(c.spread_percent, 3)} %, ${c.search_evaluations} + ${c.polish_evaluations} evaluations (swarm + polish), polish ${polishText(c)}` : dash,
          warn ? h("strong", { class: "cert-warning" }, ` ⚠ ${warn}`) : null,
        );
      }),
    );
    this.#el.copy.disabled = !t;
    this.#el.table3Csv.disabled = !t;
    this.#el.copyStatus.textContent = "";
  }

  /** Table 3 or the sweep as CSV, written by the core from the report on screen. */
  #downloadCsv(which) {
    const report = this.#report;
    if (!report) return;
    let text = null;
    try {
      text = this.#csv[which](report);
    } catch {
      text = null;
    }
    if (text === null || text === undefined) return;
    downloadBlob(new Blob([text], { type: "text/csv" }), which === "table3" ? "trackride-table3.csv" : "trackride-sweep.csv");
  }

  async #copyTable3() {
    const t = this.#report?.table3;
    if (!t) return;
    const text = table3Tsv(t);
    try {
      await navigator.clipboard.writeText(text);
    } catch {
      // Clipboard API refused (permissions, insecure origin): the selection route still works.
      const area = h("textarea", { class: "sr-only", readonly: true });
      area.value = text;
      document.body.append(area);
      area.select();
      document.execCommand("copy");
      area.remove();
    }
    this.#el.copyStatus.textContent = "Copied Table 3 as tab-separated text.";
  }

  #renderAllocationTable(report, wheels) {
    const has = Boolean(report?.equal && report?.expert);
    const columns = ALLOCS.map((a) => ({ label: a, alloc: has ? (a === "baseline" ? report.baseline : report[a]) : null }));
    replaceChildren(this.#el.alloc, allocationTable({ id: "alloc-table", caption: "Stiffness and damping per wheel", vehicle: report?.setup?.vehicle ?? null, wheels, columns }));
  }

  #renderModes(report, rows) {
    const sets = ALLOCS.map((a) => report?.modes?.[a] ?? null);
    const n = Math.max(rows, ...sets.map((s) => (s ? s.length : 0)));
    const body = h("tbody");
    for (let i = 0; i < n; i++) {
      const tr = h("tr", {}, h("th", { scope: "row" }, String(i + 1)));
      for (const s of sets) {
        const m = s?.[i];
        tr.append(h("td", { class: "shape" }, m ? m.label : dash), h("td", { class: "num" }, m ? fmtFixed(m.freq_hz, 3) : dash), h("td", { class: "num" }, m ? fmtFixed(m.damping_ratio, 3) : dash));
      }
      body.append(tr);
    }
    replaceChildren(
      this.#el.modes,
      h(
        "table",
        { class: "data", id: "modes-table" },
        h("caption", { class: "sr-only" }, "Natural frequencies and damping ratios"),
        h(
          "thead",
          {},
          h("tr", {}, h("td"), ALLOCS.map((a) => h("th", { scope: "colgroup", colspan: "3" }, ALLOC_LABEL[a]))),
          h("tr", {}, h("th", { scope: "col" }, "mode"), ALLOCS.map(() => ["shape", "f (Hz)", "ζ"].map((x) => h("th", { scope: "col" }, x)))),
        ),
        body,
      ),
    );
  }

  #buildSweep(on) {
    for (const k of Object.keys(this.#charts)) {
      if (k.startsWith("sweep-")) {
        this.#charts[k].clear();
        delete this.#charts[k];
      }
    }
    if (!on) {
      replaceChildren(this.#el.sweep, h("p", { class: "placeholder-block" }, "The sweep is off in this set-up (Study panel). Turn it on to get the five indexes against speed on each road."));
      return;
    }
    const blocks = ROADS.map((road) => {
      const grid = h("div", { class: "chart-grid five" });
      INDEX_SHORT.forEach((pi, j) => {
        this.#charts[`sweep-${road}-${j}`] = new Chart(grid, {
          title: `${road}: ${INDEX_NAMES[j]}`,
          description: `${INDEX_NAMES[j]} against speed on the ${road} road for baseline, equal and expert`,
          fileName: `trackride-sweep-${road}-${pi}`,
          size: "sm",
          legendLines: 2,
        });
      });
      return h("div", { class: "sweep-road" }, h("h4", {}, `${road} road (GJB, calibrated, see docs)`), grid);
    });
    replaceChildren(this.#el.sweep, blocks);
  }

  // ----------------------------------------------------------------- charts ---

  #drawAllocationChart(report, key) {
    drawAllocationBar(
      this.#charts[key],
      key,
      ALLOCS.map((a) => ({ label: ALLOC_LABEL[a], color: ALLOC_COLORS[a], alloc: a === "baseline" ? report.baseline : report[a] })),
    );
  }

  #drawConvergence(report) {
    const opts = RUNS.map((_, r) => this.#optimum(report, r));
    const len = Math.max(1, ...opts.map((o) => (o ? o.history.length : 0)));
    const xs = Array.from({ length: len }, (_, i) => i + 1);
    const series = [xSeries("iteration")];
    const data = [xs];
    opts.forEach((o, r) => {
      if (!o) return;
      const unit = r < 5 ? INDEX_UNITS[r] : "";
      series.push(line(r < 5 ? `${RUNS[r]} (e0 search)` : `U, ${RUNS[r]} weights`, RUN_COLORS[r], unit === "–" ? "" : unit));
      data.push(xs.map((_, i) => (i < o.history.length && o.history[i] > 0 ? finite(o.history[i]) : null)));
    });
    this.#charts.conv.draw(series.map((s) => s.label).join("|"), { series, axes: axes("iteration", "best objective (log scale)"), scales: { y: { distr: 3, log: 10 } } }, data);
  }

  /** One search's restarts, each its own line: the swarm's generations, then the polish. */
  #drawRestarts(report, r) {
    const o = this.#optimum(report, r);
    const hists = o.restart_histories?.length ? o.restart_histories : [o.history];
    const len = Math.max(1, ...hists.map((x) => x.length));
    const xs = Array.from({ length: len }, (_, i) => i + 1);
    const unit = r < 5 ? (INDEX_UNITS[r] === "–" ? "" : INDEX_UNITS[r]) : "";
    const series = [xSeries("iteration")];
    const data = [xs];
    hists.forEach((hist, k) => {
      series.push(line(`restart ${k + 1}`, RESTART_COLORS[k % RESTART_COLORS.length], unit));
      // A restart that ended early holds its last value, so every line reaches the right edge.
      data.push(xs.map((_, i) => {
        const v = i < hist.length ? hist[i] : hist[hist.length - 1];
        return v > 0 ? finite(v) : null;
      }));
    });
    this.#charts[`restarts-${r}`].draw(`restarts-${hists.length}`, { series, axes: axes("iteration", r < 5 ? `${RUNS[r]} (log)` : "U (log)"), scales: { y: { distr: 3, log: 10 } } }, data);
  }

  #responses(report) {
    return ALLOCS.map((a) => [a, report.responses[a]]).filter(([, r]) => r);
  }

  #drawResponse(report, key, letter) {
    const present = this.#responses(report);
    const base = present[0][1];
    const n = Math.min(...present.map(([, r]) => r.t_s.length));
    const sigDef = RESPONSE_SIGNALS.find((s) => s[0] === key);
    const series = [xSeries("t", "s")];
    const data = [base.t_s.slice(0, n)];
    for (const [a, r] of present) {
      series.push(line(ALLOC_LABEL[a], ALLOC_COLORS[a], sigDef[4], HISTORY));
      data.push(r[key].slice(0, n));
    }
    this.#charts[`resp-${letter}`].draw(present.map(([a]) => a).join(","), { series, axes: axes("time (s)", sigDef[3]) }, data);
  }

  #drawRoad(report) {
    const r = this.#responses(report)[0][1];
    this.#charts.road.draw(
      "road",
      {
        series: [xSeries("t", "s"), line("road under wheel 1", "#0f766e", "m", HISTORY), line("road under wheel 4", "#7c3aed", "m", HISTORY)],
        axes: axes("time (s)", "road height q (m)"),
      },
      [r.t_s, r.road1_m, r.road4_m],
    );
  }

  #drawPsd(report) {
    const present = this.#responses(report);
    const f = present[0][1].acc1_freq_hz;
    const series = [xSeries("f", "Hz")];
    const data = [f];
    const peaks = [];
    for (const [a, r] of present) {
      series.push(line(`${ALLOC_LABEL[a]} (peak ${fmtFixed(r.acc1_peak_hz, 2)} Hz)`, ALLOC_COLORS[a], "(m/s²)²/Hz"));
      data.push(r.acc1_psd.slice(0, f.length));
      peaks.push([r.acc1_peak_hz, ALLOC_COLORS[a]]);
    }
    // The peak frequency of each allocation as a dashed vertical line.
    const markPeaks = (u) => {
      const { ctx } = u;
      const { top, height } = u.bbox;
      ctx.save();
      ctx.lineWidth = 1.5 * devicePixelRatio;
      ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
      for (const [hz, color] of peaks) {
        const x = Math.round(u.valToPos(hz, "x", true));
        ctx.strokeStyle = color;
        ctx.beginPath();
        ctx.moveTo(x, top);
        ctx.lineTo(x, top + height);
        ctx.stroke();
      }
      ctx.restore();
    };
    this.#charts.psd.draw(present.map(([a]) => a).join(","), { series, axes: axes("frequency (Hz)", "PSD of z̈₁ ((m/s²)²/Hz)"), hooks: { draw: [markPeaks] } }, data);
  }

  #drawSweep(report, road) {
    const pts = report.sweep.filter((p) => p.road === road);
    const speeds = [...report.setup.study.sweep_speeds_kmh].sort((a, b) => a - b);
    INDEX_SHORT.forEach((_, j) => {
      const series = [xSeries("v", "km/h")];
      const data = [speeds];
      const unit = INDEX_UNITS[j] === "–" ? "" : INDEX_UNITS[j];
      for (const a of ALLOCS) {
        series.push(line(ALLOC_LABEL[a], ALLOC_COLORS[a], unit, { points: { show: true, size: 5 } }));
        data.push(speeds.map((v) => finite(pts.find((p) => p.speed_kmh === v)?.[a][j])));
      }
      // On a duty cycle: the largest-share condition's own optimum beside the robust design.
      const single = report.duty && pts.some((p) => p.single);
      if (single) {
        const c = report.setup.duty.conditions[report.duty.sweep_condition];
        series.push(line(`optimum for ${conditionText(c)} alone`, SINGLE_COLOR, unit, { points: { show: true, size: 5 }, dash: [6, 3] }));
        data.push(speeds.map((v) => finite(pts.find((p) => p.speed_kmh === v)?.single?.[0][j])));
      }
      this.#charts[`sweep-${road}-${j}`].draw(single ? "sweep-duty" : "sweep", { series, axes: axes("speed (km/h)", `${INDEX_SHORT[j]} (${INDEX_UNITS[j]})`) }, data);
    });
  }
}

function stopText(reason) {
  if (reason === "Stalled") return "stalled";
  if (reason === "MaxIterations") return "limit";
  return "–";
}

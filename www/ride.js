// Ride metrics on the page: the quick check's a_w (with its ISO 2631-1 comfort band),
// absorbed power and VDV rows; after a study, the ride-limited speed (6 W absorbed power) of
// baseline, equal and expert on the four GJB roads, as a table and a bar chart; and the
// obstacle response (driver acceleration over a half-round) drawn with uPlot. Everything is
// computed by the core in a pool worker (ride_task), never on this thread.
import { budgets } from "./budgets.js";
import { ALLOC_COLORS, axes, Chart, groupedBars, line, xSeries } from "./charts.js";
import { h, replaceChildren } from "./dom.js";
import { describe } from "./errors.js";
import { fmt, fmtFixed } from "./format.js";

const ROADS = ["paved", "gobi", "rough", "gravel"];
const RUNS = ["baseline", "equal", "expert"];
/** The legacy obstacle peak limit (g). */
const SHOCK_LIMIT_G = 2.5;

/** Rows for the quick check's table: a_w with its band(s), absorbed power, VDV, crest factor. */
export function rideRows(ride, label) {
  const row = (name, value, unit, id) => h("tr", { id }, h("th", { scope: "row" }, name), h("td", { class: "num" }, value), h("td", {}, unit));
  return [
    row("a_w (ISO 2631-1 Wk)", ride ? fmt(ride.aw_m_per_s2) : "–", "m/s²", "quick-aw"),
    row("comfort band (ISO 2631-1 Annex C)", ride ? label : "–", "", "quick-band"),
    row("absorbed power (Pradko–Lee)", ride ? fmt(ride.absorbed_power_w) : "–", "W", "quick-power"),
    row("VDV of the weighted signal", ride ? fmt(ride.vdv_m_per_s175) : "–", "m/s^1.75", "quick-vdv"),
    row("crest factor", ride ? fmtFixed(ride.crest_factor, 2) : "–", "", "quick-crest"),
  ];
}

/** The ride panel in the results: ride-limited speeds and the obstacle response. */
export class RidePanel {
  #pool;
  #report = null;
  #table;
  #bars;
  #barsChart;
  #status;
  #shockStatus;
  #chart;
  #height;
  #speed;
  #which;
  #generation = 0;

  constructor(root, { pool }) {
    this.#pool = pool;
    this.#status = h("p", { class: "note", id: "ride-limit-status", "aria-live": "polite" }, "Ride-limited speeds appear after a study.");
    this.#table = h("div", { id: "ride-limit-table", class: "table-wrap" });
    this.#bars = h("div", { id: "ride-limit-bars" });
    this.#height = h("select", { id: "shock-height" }, ...[4, 6, 8, 10, 12].map((x) => h("option", { value: String(x), selected: x === 8 }, `${x} in`)));
    this.#speed = h("input", { id: "shock-speed", type: "number", min: "0.1", max: "150", step: "0.5", value: "20" });
    this.#which = h("select", { id: "shock-alloc" }, ...RUNS.map((r) => h("option", { value: r, disabled: r !== "baseline" }, r)));
    this.#shockStatus = h("p", { class: "note", id: "shock-status", "aria-live": "polite" }, "");
    const chartHost = h("div", { id: "shock-chart" });
    replaceChildren(
      root,
      h("h3", {}, "Ride-limited speed (absorbed power 6 W at the driver)"),
      h("p", { class: "note" }, "Solved to 0.1 km/h over 5–100 km/h on the calibrated GJB presets (SPEC, not measured data); the 6 W limit is the mobility models' rule of thumb."),
      this.#status,
      this.#table,
      this.#bars,
      h("h3", {}, "Obstacle response (half-round)"),
      h(
        "div",
        { class: "quick-controls" },
        h("div", { class: "field" }, h("label", { for: "shock-height" }, "Height"), this.#height),
        h("div", { class: "field" }, h("label", { for: "shock-speed" }, "Speed (km/h)"), this.#speed),
        h("div", { class: "field" }, h("label", { for: "shock-alloc" }, "Allocation"), this.#which),
        h("button", { type: "button", id: "shock-run", onclick: () => this.drawShock() }, "Draw"),
      ),
      this.#shockStatus,
      chartHost,
    );
    this.#barsChart = new Chart(this.#bars, {
      title: "Ride-limited speed at 6 W",
      description: "Ride-limited speed (absorbed power 6 W) of baseline, equal and expert on each GJB road, as grouped bars",
      fileName: "trackride-ride-limits",
      size: "sm",
    });
    this.#chart = new Chart(chartHost, {
      title: "Driver vertical acceleration over the obstacle",
      description: "Driver acceleration in g against time, filtered (30 Hz) and unfiltered, with the 2.5 g line",
      fileName: "trackride-obstacle",
      onDemand: true,
    });
  }

  /** A report arrived: once it holds both optima, compute the ride-limit table (once). */
  setReport(report) {
    const ready = report?.equal && report?.expert && report?.table3;
    for (const opt of this.#which.options) opt.disabled = opt.value !== "baseline" && !report?.[opt.value];
    if (!ready || this.#report === report || this.#report?.equal === report.equal) {
      this.#report = ready ? report : this.#report;
      return;
    }
    this.#report = report;
    this.#computeLimits(report);
  }

  #allocation(report, which) {
    if (which === "baseline") return { ks_n_per_m: report.baseline.ks, cs_ns_per_m: report.baseline.cs };
    const o = report[which];
    return { ks_n_per_m: o.ks, cs_ns_per_m: o.cs };
  }

  async #computeLimits(report) {
    const gen = ++this.#generation;
    this.#status.textContent = "Solving the ride-limited speeds in a worker…";
    const allocations = RUNS.map((name) => ({ name, ...this.#allocation(report, name) }));
    try {
      const { output } = await this.#pool.ride("limits", report.setup, { allocations, limit_w: 6.0 }, { step: "the ride-limited speeds", budgetMs: budgets.simulationMs });
      if (gen !== this.#generation) return;
      this.#renderLimits(output);
      this.#status.textContent = "Lowest speed at which the driver's absorbed power reaches 6 W.";
      this.#root()?.dispatchEvent(new CustomEvent("ride-limits", { bubbles: true }));
    } catch (e) {
      if (gen === this.#generation) this.#status.textContent = `Ride-limited speeds failed: ${describe(e)}`;
    }
  }

  #root() {
    return this.#table.parentElement;
  }

  #renderLimits(rows) {
    const cell = (name, road) => rows.find((r) => r.name === name && r.road === road);
    const text = (r) => (r.result.speed_kmh != null ? fmtFixed(r.result.speed_kmh, 1) : r.result.outcome === "not_reached" ? "> 100" : "≤ 5");
    const head = h("tr", {}, h("th", { scope: "col" }, "road"), ...RUNS.map((n) => h("th", { scope: "col" }, `${n} (km/h)`)));
    const body = ROADS.map((road) => h("tr", {}, h("th", { scope: "row" }, road), ...RUNS.map((n) => h("td", { class: "num", title: cell(n, road)?.text ?? "" }, cell(n, road) ? text(cell(n, road)) : "–"))));
    replaceChildren(this.#table, h("table", { class: "data compact" }, h("thead", {}, head), h("tbody", {}, body)));
    this.#drawBars(rows);
  }

  #drawBars(rows) {
    const xs = ROADS.map((_, i) => i + 1);
    const series = [xSeries("road")];
    const data = [xs];
    RUNS.forEach((name, k) => {
      series.push(line(name, ALLOC_COLORS[name], "km/h", { fill: `${ALLOC_COLORS[name]}cc`, width: 0, paths: groupedBars(k, RUNS.length), points: { show: false }, fillTo: 0 }));
      // Not reached below 100 km/h: drawn to 100 (the table says "> 100"); below 5: to 5.
      data.push(
        ROADS.map((road) => {
          const r = rows.find((x) => x.name === name && x.road === road);
          return r ? r.result.speed_kmh ?? (r.result.outcome === "not_reached" ? 100 : 5) : null;
        }),
      );
    });
    const roadAxes = axes("road", "speed (km/h)");
    this.#barsChart.draw(
      "ride-limit-bars",
      {
        series,
        axes: [{ ...roadAxes[0], splits: () => xs, values: (u, s) => s.map((v) => ROADS[v - 1] ?? "") }, roadAxes[1]],
        scales: { x: { time: false, range: [0.5, ROADS.length + 0.5] }, y: { range: [0, 105] } },
        cursor: { drag: { x: false, y: false } },
      },
      data,
    );
  }

  /** Draws the obstacle response of the chosen allocation at the chosen height and speed. */
  async drawShock() {
    const report = this.#report;
    const which = this.#which.value;
    const setup = report?.setup;
    if (!setup) {
      this.#shockStatus.textContent = "Run a study first: the response uses its set-up and allocations.";
      return;
    }
    // The rest of the crossing (time step, lead-in, wheel radius) takes the core's defaults.
    const shock = { height_in: Number(this.#height.value), speed_kmh: Number(this.#speed.value), one_track: false };
    this.#shockStatus.textContent = "Computing the crossing in a worker…";
    try {
      const { output: r } = await this.#pool.ride("shock", setup, { allocation: this.#allocation(report, which), shock }, { step: "the obstacle response", budgetMs: budgets.simulationMs });
      const hist = r.history;
      const limit = hist.t_s.map(() => SHOCK_LIMIT_G);
      this.#chart.draw(
        "shock",
        {
          series: [{ label: "t (s)" }, { label: "filtered 30 Hz (g)", stroke: "#1f77b4" }, { label: "unfiltered (g)", stroke: "#bbb" }, { label: "2.5 g", stroke: "#d62728", dash: [6, 4] }],
          axes: [{ label: "time (s)" }, { label: "driver acceleration (g)" }],
        },
        [hist.t_s, hist.acc_filtered_g, hist.acc_g, limit],
      );
      const lift = r.lift_off_wheels.length ? ` Lift-off: wheel(s) ${r.lift_off_wheels.join(", ")} leave the ground, so the linear model is not valid at this speed.` : " No wheel leaves the ground.";
      this.#shockStatus.textContent = `${which}, ${shock.height_in} in at ${shock.speed_kmh} km/h: peak ${fmtFixed(r.peak_g, 2)} g (filtered), ${fmtFixed(r.peak_unfiltered_g, 2)} g unfiltered.${lift}`;
      this.#root()?.dispatchEvent(new CustomEvent("shock-drawn", { bubbles: true }));
    } catch (e) {
      this.#shockStatus.textContent = `Obstacle response failed: ${describe(e)}`;
    }
  }
}

// An allocation per wheel, as a table and as grouped bars: the results draw the baseline with
// the equal and expert optima, the trade-off front draws the baseline with a chosen point of
// the front. Both call these, so the two views read the same.
import { axes, groupedBars, line, xSeries } from "./charts.js";
import { h } from "./dom.js";
import { fmt, fmtFixed } from "./format.js";

const dash = "–";

/**
 * The per-wheel table: wheel, side, lz, then ks (kN/m) and cs (kN s/m) of each column.
 * `columns` is `[{label, alloc}]` with `alloc` = `{ks, cs}` (N/m, N s/m) or null (dashes);
 * `vehicle` (the set-up's) gives sides and lever arms, or null.
 */
export function allocationTable({ id, caption, vehicle, wheels, columns }) {
  const body = h("tbody");
  for (let i = 0; i < wheels; i++) {
    const cell = (a, key) => h("td", { class: "num" }, a ? fmt(a[key][i] / 1e3) : dash);
    body.append(
      h(
        "tr",
        {},
        h("th", { scope: "row" }, String(i + 1)),
        h("td", {}, vehicle ? (vehicle.wheels[i].ly_m > 0 ? "left" : "right") : dash),
        h("td", { class: "num" }, vehicle ? fmtFixed(vehicle.wheels[i].lz_m, 3) : dash),
        columns.map((c) => cell(c.alloc, "ks")),
        columns.map((c) => cell(c.alloc, "cs")),
      ),
    );
  }
  const n = String(columns.length);
  return h(
    "table",
    { class: "data", id },
    h("caption", { class: "sr-only" }, caption),
    h(
      "thead",
      {},
      h("tr", {}, h("td", { colspan: "3" }), h("th", { scope: "colgroup", colspan: n }, "ks (kN/m)"), h("th", { scope: "colgroup", colspan: n }, "cs (kN s/m)")),
      h("tr", {}, ["wheel", "side", "lz (m)", ...columns.map((c) => c.label), ...columns.map((c) => c.label)].map((x) => h("th", { scope: "col" }, x))),
    ),
    body,
  );
}

/**
 * Grouped bars of ks and cs per wheel on two charts (charts.js `Chart`s), one bar per column
 * and wheel. `columns` is `[{label, color, alloc: {ks, cs}}]`.
 */
export function drawAllocationBars(ksChart, csChart, columns) {
  drawAllocationBar(ksChart, "ks", columns);
  drawAllocationBar(csChart, "cs", columns);
}

const BAR_UNITS = { ks: ["kN/m", "ks (kN/m)"], cs: ["kN s/m", "cs (kN s/m)"] };

/** One of the two bar charts: `key` "ks" or "cs" of every column's allocation, per wheel. */
export function drawAllocationBar(chart, key, columns) {
  const n = columns[0].alloc.ks.length;
  const xs = Array.from({ length: n }, (_, i) => i + 1);
  const [unit, label] = BAR_UNITS[key];
  const series = [xSeries("wheel")];
  const data = [xs];
  columns.forEach((c, k) => {
    series.push(line(c.label, c.color, unit, { fill: `${c.color}cc`, width: 0, paths: groupedBars(k, columns.length), points: { show: false }, fillTo: 0 }));
    data.push(c.alloc[key].map((v) => v / 1e3));
  });
  chart.draw(
    `bars-${n}-${columns.map((c) => c.label).join("|")}`,
    {
      series,
      axes: [{ ...axes("wheel", label)[0], splits: () => xs, values: (u, s) => s.map((v) => String(v)) }, axes("wheel", label)[1]],
      scales: { x: { time: false, range: [0.5, n + 0.5] }, y: { range: (u, min, max) => [0, max * 1.08] } },
      cursor: { drag: { x: false, y: false } },
    },
    data,
  );
}

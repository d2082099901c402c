// An allocation per wheel, as a table and as grouped bars: the results draw the baseline with
// the equal and expert optima, the trade-off front draws the baseline with a chosen point of
// the front. Both call these, so the two views read the same.
import uPlot from "./vendor/uPlot.esm.js";
import { axes, line, xSeries } from "./charts.js";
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
  const n = columns[0].alloc.ks.length;
  const xs = Array.from({ length: n }, (_, i) => i + 1);
  for (const [chart, key, unit, label] of [
    [ksChart, "ks", "kN/m", "ks (kN/m)"],
    [csChart, "cs", "kN s/m", "cs (kN s/m)"],
  ]) {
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
}

// `count` bars per wheel side by side: series k takes the k-th share of 78 % of the slot.
function groupedBars(k, count) {
  const width = 0.78 / count;
  return uPlot.paths.bars({
    size: [1, Infinity],
    disp: {
      x0: { unit: 3, values: (u) => u.data[0].map((x) => x - (count / 2) * width + k * width) },
      size: { unit: 3, values: () => [width * 0.95] },
    },
  });
}

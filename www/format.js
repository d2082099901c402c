// Number formatting shared by the page and its tests (plain module: no DOM, runs in Node),
// so a test can format the CLI's numbers exactly as the page shows them.

/** Index names and units in SPEC order (mirrors src/indexes.rs NAMES and UNITS). */
export const INDEX_NAMES = [
  "PI1 driver acceleration",
  "PI2 wheel travel",
  "PI3 damper velocity",
  "PI4 pitch acceleration",
  "PI5 dynamic load",
];
export const INDEX_SHORT = ["PI1", "PI2", "PI3", "PI4", "PI5"];
export const INDEX_UNITS = ["m/s²", "m", "m/s", "rad/s²", "–"];

/** The ride metrics a study can add as extra indexes (mirrors src/indexes.rs ExtraIndex). */
export const EXTRA_INDEXES = {
  aw: { short: "a_w", name: "a_w ISO 2631-1 weighted acceleration", unit: "m/s²" },
  power: { short: "P_abs", name: "P_abs absorbed power (Pradko–Lee)", unit: "W" },
};

/** Four significant digits in fixed notation for ordinary magnitudes, else exponential. */
export function fmt(x, digits = 4) {
  if (x === null || x === undefined) return "–";
  if (Number.isNaN(x)) return "NaN";
  if (!Number.isFinite(x)) return x > 0 ? "∞" : "−∞";
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e-3 && a < 10 ** digits) return x.toPrecision(digits);
  return x.toExponential(digits - 1);
}

/** Digits after the decimal point of a fixed-notation string (0 for exponential forms). */
function decimalsOf(s) {
  if (/e/i.test(s)) return null;
  const dot = s.indexOf(".");
  return dot < 0 ? 0 : s.length - dot - 1;
}

/** A difference shown with as many decimals as the row's initial value, so columns line up. */
export function fmtLike(x, reference) {
  if (x === null || x === undefined) return "–";
  if (!Number.isFinite(x)) return fmt(x);
  const d = decimalsOf(fmt(reference));
  return d === null ? x.toExponential(3) : x.toFixed(d);
}

/** A ratio as a percentage with two decimals, e.g. 0.1234 -> "12.34%". */
export function fmtPercent(r) {
  if (r === null || r === undefined) return "–";
  if (!Number.isFinite(r)) return fmt(r);
  return `${(100 * r).toFixed(2)}%`;
}

/** Fixed decimals, for quantities with a natural resolution (Hz, kN/m). */
export function fmtFixed(x, decimals) {
  if (x === null || x === undefined) return "–";
  if (!Number.isFinite(x)) return fmt(x);
  return x.toFixed(decimals);
}

export const TABLE3_COLUMNS = [
  "initial",
  "equal",
  "equal difference",
  "equal reduction",
  "expert",
  "expert difference",
  "expert reduction",
];

/**
 * The rows of Table 3 as the page shows them. `t` is a report's `table3`. Each row:
 * `{name, unit, cells: [7 strings], best}` where `best` is the index into `cells` (0, 1 or
 * 4) of the lowest value among initial, equal and expert (every index is lower-is-better).
 */
export function table3Rows(t) {
  const row = (name, unit, initial, equal, equalDiff, equalRed, expert, expertDiff, expertRed) => {
    const values = [initial, equal, expert];
    let bestK = 0;
    for (let k = 1; k < 3; k++) if (values[k] < values[bestK]) bestK = k;
    return {
      name,
      unit,
      cells: [fmt(initial), fmt(equal), fmtLike(equalDiff, initial), fmtPercent(equalRed), fmt(expert), fmtLike(expertDiff, initial), fmtPercent(expertRed)],
      best: [0, 1, 4][bestK],
    };
  };
  const five = INDEX_NAMES.map((name, j) =>
    row(name, INDEX_UNITS[j], t.initial[j], t.equal[j], t.equal_difference[j], t.equal_reduction[j], t.expert[j], t.expert_difference[j], t.expert_reduction[j]),
  );
  // Extra indexes (setup version 2) follow the five, in the setup's order.
  const extra = (t.extra ?? []).map((x) =>
    row(EXTRA_INDEXES[x.index].name, EXTRA_INDEXES[x.index].unit, x.initial, x.equal, x.equal_difference, x.equal_reduction, x.expert, x.expert_difference, x.expert_reduction),
  );
  return [...five, ...extra];
}

/** Table 3 as tab-separated text with a header row (what the Copy button puts on the clipboard). */
export function table3Tsv(t) {
  const head = ["index", "unit", ...TABLE3_COLUMNS].join("\t");
  const rows = table3Rows(t).map((r) => [r.name, r.unit, ...r.cells].join("\t"));
  return [head, ...rows].join("\n") + "\n";
}

/** Seconds as "12 s", "2 min 05 s". */
export function fmtDuration(s) {
  if (!Number.isFinite(s) || s < 0) return "–";
  if (s < 10) return `${s.toFixed(1)} s`;
  if (s < 60) return `${Math.round(s)} s`;
  const m = Math.floor(s / 60);
  const r = Math.round(s - 60 * m);
  return `${m} min ${String(r).padStart(2, "0")} s`;
}

/** A whole number with thin-space thousands separators, independent of the browser locale. */
export function fmtCount(n) {
  return String(Math.round(n)).replace(/\B(?=(\d{3})+(?!\d))/g, "\u202f");
}

// The results of a study on a duty cycle: condition by condition, the robust design (the
// mission's equal-weight optimum) against that condition's own single-condition optimum,
// index by index, with what the robust design gives up or wins there. One section of the
// results grid (results.js), hidden for a single-condition study.
//
// Every index value comes from the core's report (`report.duty`, src/study/report.rs
// DutyReport); the only arithmetic here is the relative difference shown beside them.
import { h, replaceChildren } from "./dom.js";
import { fmt, fmtFixed, fmtPercent, INDEX_NAMES, INDEX_SHORT, INDEX_UNITS } from "./format.js";

const dash = "–";

/** "gobi", "iso-c" or a custom spectrum object, in words. */
export function roadText(road) {
  if (typeof road === "string") return road.startsWith("iso-") ? `ISO class ${road.slice(4).toUpperCase()}` : road;
  return `custom ${road?.kind ?? "spectrum"}`;
}

/** "gobi at 50 km/h" */
export function conditionText(c) {
  // The speed as the user typed it (a set-up value, not a computed one).
  return `${roadText(c.road)} at ${String(c.speed_kmh)} km/h`;
}

/** Robust against single, relative to single (lower is better for every index and for U). */
function versus(robust, single) {
  if (!Number.isFinite(robust) || !Number.isFinite(single) || single === 0) return { text: dash, kind: "" };
  const r = (robust - single) / single;
  if (Math.abs(r) < 5e-5) return { text: "same", kind: "same" };
  return r > 0 ? { text: `+${fmtPercent(r)} (gives up)`, kind: "gives-up" } : { text: `${fmtPercent(r)} (wins)`, kind: "wins" };
}

const violationText = (v) => (v === 0 ? "feasible" : Number.isFinite(v) ? `violates (${fmt(v)})` : dash);

export class DutyResults {
  #section;
  #summary;
  #table;
  #alloc;
  #key = null;

  /** `results`: the Results view, whose grid gets this section (first, ahead of e0). */
  constructor(results) {
    this.#summary = h("p", { class: "note", id: "duty-summary" });
    this.#table = h("div", { class: "table-wrap" });
    this.#alloc = h("div", {});
    this.#section = results.addSection(
      "res-duty",
      "Duty cycle: the robust design against each condition's own optimum",
      { span: "all", before: "res-e0" },
      this.#summary,
      this.#table,
      this.#alloc,
    );
    this.#section.hidden = true;
  }

  reset(setup) {
    this.#key = null;
    this.#section.hidden = !setup?.duty;
    replaceChildren(this.#summary);
    replaceChildren(this.#table, h("p", { class: "placeholder-block" }, "Filled in when the study's last stage rates the designs in every condition."));
    replaceChildren(this.#alloc);
  }

  render(report) {
    const d = report?.duty ?? null;
    this.#section.hidden = !d;
    if (!d) return;
    const key = `${d.conditions.length}:${Boolean(report.equal)}`;
    if (key === this.#key) return;
    this.#key = key;
    const asked = report.setup.duty?.conditions.length ?? d.conditions.length;
    const rules = d.aggregate.map((a, j) => `${INDEX_SHORT[j]} ${a === "worst" ? "worst condition" : "mean"}`).join(", ");
    replaceChildren(
      this.#summary,
      `${asked} condition${asked === 1 ? "" : "s"}, shares ${d.shares.share.map((s) => `${fmtFixed(100 * s, 1)} %`).join(", ")}`,
      d.shares.normalised ? h("strong", { class: "normalised" }, " (normalised: the shares given did not sum to 1)") : "",
      `. The mission's value of each index: ${rules}. Table 3, e0 and the recommended allocation above are the mission's; the robust design here is the mission's equal-weight optimum. Each condition's own optimum is the best U (equal weights, under that condition's own e0) among the allocations the study rated there.`,
    );
    if (!d.conditions.length) return;
    this.#renderTable(report, d, asked);
    this.#renderAllocations(report, d);
  }

  #renderTable(report, d, asked) {
    const body = [];
    d.conditions.forEach((c, n) => {
      const group = h("tbody", { "data-condition": String(n + 1) });
      group.append(
        h(
          "tr",
          { class: "group" },
          h("th", { scope: "rowgroup", colspan: "5" }, `${n + 1}. ${conditionText(c)}, ${fmtFixed(100 * c.share, 1)} % of the time`),
        ),
      );
      const row = (label, unit, base, robust, single, vs, attrs) =>
        h(
          "tr",
          attrs,
          h("th", { scope: "row" }, label, unit ? h("span", { class: "unit" }, ` (${unit})`) : null),
          h("td", { class: "num", "data-col": "baseline" }, base),
          h("td", { class: "num", "data-col": "robust" }, robust),
          h("td", { class: "num", "data-col": "single" }, single),
          h("td", { class: `vs ${vs.kind}`, "data-col": "versus" }, vs.text),
        );
      INDEX_NAMES.forEach((name, j) => {
        const robust = c.table3.equal[j];
        const single = c.single.pi[j];
        group.append(row(name, INDEX_UNITS[j] === "–" ? "" : INDEX_UNITS[j], fmt(c.table3.initial[j]), fmt(robust), fmt(single), versus(robust, single), { "data-index": INDEX_SHORT[j] }));
      });
      group.append(row("U, equal weights, this condition's e0", "", dash, fmt(c.robust_u), fmt(c.single.u), versus(c.robust_u, c.single.u), { "data-index": "U" }));
      group.append(
        row("constraints", "", violationText(c.violation[0]), violationText(c.violation[1]), violationText(c.single.violation), { text: "", kind: "" }, { "data-index": "violation" }),
      );
      body.push(group);
    });
    const missing = asked - d.conditions.length;
    replaceChildren(
      this.#table,
      h(
        "table",
        { class: "data duty-results", id: "duty-results" },
        h("caption", {}, "Per condition: the baseline, the robust design and that condition's single-condition optimum. Lower is better for every index; the last column is (robust − single)/single."),
        h("thead", {}, h("tr", {}, ["index", "baseline", "robust (mission, equal)", "single-condition optimum", "robust vs single"].map((t) => h("th", { scope: "col" }, t)))),
        body,
      ),
      missing > 0 ? h("p", { class: "note" }, `${missing} condition${missing === 1 ? "" : "s"} left out: no allocation the study rated is feasible in that condition alone.`) : null,
    );
  }

  /** Per condition, ks and cs of its own optimum beside the robust design's. */
  #renderAllocations(report, d) {
    const robust = report.equal;
    if (!robust) return;
    const blocks = d.conditions.map((c, n) => {
      const body = h("tbody");
      robust.ks.forEach((_, i) =>
        body.append(
          h(
            "tr",
            {},
            h("th", { scope: "row" }, String(i + 1)),
            [robust.ks[i], c.single.ks[i], robust.cs[i], c.single.cs[i]].map((x) => h("td", { class: "num" }, fmt(x / 1e3))),
          ),
        ),
      );
      return h(
        "details",
        { class: "duty-alloc" },
        h("summary", {}, `Allocation: robust against the optimum for ${n + 1}. ${conditionText(c)}`),
        h(
          "div",
          { class: "table-wrap" },
          h(
            "table",
            { class: "data", "data-condition": String(n + 1) },
            h("caption", { class: "sr-only" }, `Stiffness and damping per wheel, robust and for condition ${n + 1}`),
            h(
              "thead",
              {},
              h("tr", {}, h("td"), h("th", { scope: "colgroup", colspan: "2" }, "ks (kN/m)"), h("th", { scope: "colgroup", colspan: "2" }, "cs (kN s/m)")),
              h("tr", {}, ["wheel", "robust", "single", "robust", "single"].map((t) => h("th", { scope: "col" }, t))),
            ),
            body,
          ),
        ),
      );
    });
    replaceChildren(this.#alloc, blocks);
  }
}

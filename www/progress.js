// Per-stage progress: the seven searches and the finish stage, each with a <progress> bar,
// its iteration, best value and state, plus one summary line with an ETA. The numbers are
// the core's (Study.progress()); this file only lays them out.
import { h, replaceChildren } from "./dom.js";
import { fmt, fmtCount, fmtDuration, INDEX_NAMES } from "./format.js";

/**
 * Writes `value` to `el[prop]` only when it differs. The view is updated several times a
 * second while a study runs, and most of its figures stand still between updates; an
 * unchanged write would still replace a text node or set an attribute, and so mark the page's
 * style and layout for another pass on the thread that draws it.
 */
function put(el, prop, value) {
  if (el[prop] !== value) el[prop] = value;
}

const RUN_LABELS = {
  PI1: `single: ${INDEX_NAMES[0]}`,
  PI2: `single: ${INDEX_NAMES[1]}`,
  PI3: `single: ${INDEX_NAMES[2]}`,
  PI4: `single: ${INDEX_NAMES[3]}`,
  PI5: `single: ${INDEX_NAMES[4]}`,
  equal: "fused: equal weights (U)",
  expert: "fused: expert weights (U)",
};

export const PHASE_TEXT = {
  singles: "single-index searches (e0)",
  fused: "fused searches",
  repair: "self-check: re-running single searches a fused optimum beat",
  refused: "fused searches against the corrected e0",
  continued: "fused optima polished further with the budget left",
  finish: "response histories and sweep",
  done: "done",
  cancelled: "cancelled",
};

export class ProgressView {
  #rows = [];
  #finish;
  #summary;

  constructor(root) {
    const body = h("tbody");
    for (const name of Object.keys(RUN_LABELS)) {
      const bar = h("progress", { max: "1", value: "0", "aria-label": `${RUN_LABELS[name]} progress` });
      const row = {
        name,
        bar,
        iter: h("td", { class: "num" }, "–"),
        best: h("td", { class: "num" }, "–"),
        state: h("td", {}, "waiting"),
      };
      body.append(h("tr", {}, h("th", { scope: "row" }, RUN_LABELS[name]), h("td", {}, bar), row.iter, row.best, row.state));
      this.#rows.push(row);
    }
    const fbar = h("progress", { max: "1", value: "0", "aria-label": "finish stage progress" });
    this.#finish = { bar: fbar, iter: h("td", { class: "num" }, "–"), state: h("td", {}, "waiting") };
    body.append(h("tr", {}, h("th", { scope: "row" }, "finish: responses and sweep"), h("td", {}, fbar), this.#finish.iter, h("td", { class: "num" }, ""), this.#finish.state));
    this.#summary = h("p", { class: "progress-summary", id: "progress-summary" }, "Not started.");
    replaceChildren(
      root,
      h(
        "table",
        { class: "progress-table", id: "progress-table" },
        h("caption", { class: "sr-only" }, "Progress of each stage"),
        h("colgroup", {}, ["stage", "bar", "iter", "best", "state"].map((c) => h("col", { class: `c-${c}` }))),
        h("thead", {}, h("tr", {}, ["stage", "progress", "iteration", "best value", "state"].map((t) => h("th", { scope: "col" }, t)))),
        body,
      ),
      this.#summary,
    );
  }

  reset() {
    for (const r of this.#rows) {
      r.bar.max = 1;
      r.bar.value = 0;
      r.iter.textContent = "–";
      r.best.textContent = "–";
      r.state.textContent = "waiting";
    }
    this.#finish.bar.max = 1;
    this.#finish.bar.value = 0;
    this.#finish.iter.textContent = "–";
    this.#finish.state.textContent = "waiting";
    this.#summary.textContent = "Not started.";
  }

  /** `p`: Study.progress(); `elapsedS`: wall time since Run; `ended`: final status or null. */
  update(p, elapsedS, ended = null) {
    p.runs.forEach((run, k) => {
      const r = this.#rows[k];
      if (!r) return;
      put(r.bar, "max", run.max_iterations);
      put(r.bar, "value", run.state === "done" ? run.max_iterations : run.iteration);
      put(r.iter, "textContent", `${run.iteration} / ${run.max_iterations}`);
      put(r.best, "textContent", run.best === undefined || run.best === null ? "–" : fmt(run.best));
      put(r.state, "textContent", run.state === "done" ? `done (${run.iteration} it.)` : run.state);
    });
    const f = this.#finish;
    put(f.bar, "max", Math.max(1, p.finish_total));
    put(f.bar, "value", p.finish_done);
    put(f.iter, "textContent", `${p.finish_done} / ${p.finish_total}`);
    put(f.state, "textContent", p.phase === "done" ? "done" : p.phase === "finish" ? "running" : p.finish_done > 0 ? "stopped" : "waiting");
    const done = p.evaluations;
    const left = p.evaluations_left_at_most;
    let eta = "";
    if (!ended && done > 0 && left > 0) eta = ` · at most ${fmtDuration((elapsedS * left) / done)} of searching left`;
    else if (!ended && p.phase === "finish") eta = ` · finishing ${p.finish_done} of ${p.finish_total}`;
    const phase = ended && ended !== "done" ? ended : PHASE_TEXT[p.phase] ?? p.phase;
    put(this.#summary, "textContent", `${phase} · ${fmtCount(done)} evaluations (at most ${fmtCount(done + left)}) · ${fmtDuration(elapsedS)} elapsed${eta}`);
  }
}

// The particle swarm: its size, its budget, the search method (robust restarts + polish, or the
// paper's plain swarm) and its tuning.
// One panel of the set-up form (setup-form.js): it builds its inputs through the form's field
// builders (`ui`), which bind each input to one path of the single Setup object.
import { h } from "../dom.js";

/** The core's defaults of the `search` keys this panel sets (src/pso.rs, `SearchSettings`). */
const SEARCH_DEFAULTS = { method: "robust", length: 1 };
/** The longest search length the core accepts (src/pso.rs, `SEARCH_LENGTH`). */
export const SEARCH_LENGTH_MAX = 8;

export class PsoPanel {
  #ui;

  constructor(ui) {
    this.#ui = ui;
    this.el = this.#build();
  }

  /**
   * Sets `search[key]` in the set-up (`undefined` drops it). The core leaves `search` out while
   * it holds the defaults (old links and reports stay as they were), so a key at its default
   * is dropped, and then `search` itself when nothing else is set there; other keys a link or
   * file brought stay.
   */
  #setSearch(key, value) {
    const search = { ...(this.#ui.state.search ?? {}), [key]: value };
    if (value === undefined) delete search[key];
    for (const [k, d] of Object.entries(SEARCH_DEFAULTS)) if (search[k] === d) delete search[k];
    if (Object.keys(search).length === 0) delete this.#ui.state.search;
    else this.#ui.state.search = search;
  }

  /** The search length, bound to `search.length` (1 … 8). */
  #lengthSelect() {
    const options = Array.from({ length: SEARCH_LENGTH_MAX }, (_, k) => [String(k + 1), k === 0 ? "×1 (standard)" : `×${k + 1}`]);
    return this.#ui.select(
      ["search", "length"],
      "Search length",
      options,
      (value) => this.#setSearch("length", Number(value)),
      String(this.#ui.state.search?.length ?? SEARCH_DEFAULTS.length),
    );
  }

  /** The search method, bound to `search.method`; the default (robust) shows when it is absent. */
  #methodSelect() {
    return this.#ui.select(
      ["search", "method"],
      "Search method",
      [
        ["robust", "robust: restarts + polish"],
        ["paper", "paper: one plain swarm"],
      ],
      (method) => this.#setSearch("method", method),
      this.#ui.state.search?.method ?? SEARCH_DEFAULTS.method,
    );
  }

  /**
   * `search.starts`, when the set-up has any: the allocations every search also starts from
   * ("Search again, longer" hands over the optima of the study on screen; a link or a
   * project file may carry them too). Shown, with the way to drop them, because they shape
   * the result; the core checks them (its errors name `search.starts[i]…` and show here).
   */
  #startsLine() {
    const starts = this.#ui.state.search?.starts ?? [];
    if (starts.length === 0) return null;
    const line = h("div", { class: "row-actions", id: "search-starts" });
    const clear = h(
      "button",
      {
        type: "button",
        id: "clear-starts",
        onclick: () => {
          this.#setSearch("starts", undefined);
          line.remove();
          this.#ui.changed();
        },
      },
      "Clear starts",
    );
    line.append(
      h("span", { class: "hint" }, `Starts: every search also starts from ${starts.length} allocation${starts.length === 1 ? "" : "s"} (the optima of the study this one continues), so with the same set-up each optimum matches or betters that study's.`),
      clear,
      this.#ui.target("search.starts", line),
    );
    return line;
  }

  #build() {
    const p = ["pso"];
    return this.#ui.panel(
      "PSO",
      h(
        "div",
        { class: "grid" },
        this.#ui.number([...p, "particles"], { label: "Particles", int: true, hint: "2 … 1000", min: 2, max: 1000 }),
        this.#ui.number([...p, "max_iterations"], { label: "Iterations (most)", int: true, hint: "1 … 100000", min: 1, max: 100000 }),
        this.#methodSelect(),
        this.#lengthSelect(),
      ),
      this.#startsLine(),
      h(
        "p",
        { class: "note" },
        "Robust: independent swarms from structured and Latin-hypercube starts, each polished by a bounded pattern search (PI2 and the fused optima by the travel polish: linear programs over the travel peaks); their spread is each optimum's certificate. Paper: the paper's single PSO, to reproduce its Table 3 as it ran. Search length (robust only): ×N runs every swarm N times as long and lets the study spend N times its budget of evaluations, for N times the time; longer searches miss the best allocation less often (measured on 56 optima against the best of searches 20 times the default, 20 times ×2 and 20 times ×8: ×1 misses 5 by more than 0.5 %, all of them fused optima; docs/MODEL.md §7).",
      ),
      h(
        "details",
        {},
        h("summary", {}, "Swarm tuning"),
        h(
          "div",
          { class: "grid" },
          this.#ui.number([...p, "inertia_start"], { label: "Inertia at start", hint: "0 … 1.5" }),
          this.#ui.number([...p, "inertia_end"], { label: "Inertia at end", hint: "0 … 1.5" }),
          this.#ui.number([...p, "c1"], { label: "Cognitive weight c1", hint: "0 … 4" }),
          this.#ui.number([...p, "c2"], { label: "Social weight c2", hint: "0 … 4" }),
          this.#ui.number([...p, "velocity_clamp"], { label: "Velocity clamp", unit: "fraction of range", hint: "0 < f ≤ 1" }),
          this.#ui.number([...p, "stall_iterations"], { label: "Stall window", unit: "iterations", int: true, hint: "1 … 100000" }),
          this.#ui.number([...p, "stall_tolerance"], { label: "Stall tolerance", unit: "relative", hint: "0 ≤ tol < 1" }),
        ),
      ),
    );
  }
}

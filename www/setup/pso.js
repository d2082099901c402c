// The particle swarm: its size, its budget, the search method (robust restarts + polish, or the
// paper's plain swarm) and its tuning.
// One panel of the set-up form (setup-form.js): it builds its inputs through the form's field
// builders (`ui`), which bind each input to one path of the single Setup object.
import { h } from "../dom.js";

export class PsoPanel {
  #ui;

  constructor(ui) {
    this.#ui = ui;
    this.el = this.#build();
  }


  /**
   * The search length, bound to `search.length` (1 … 8; the core leaves it out at 1, and this
   * select removes it, and `search` with it when nothing else is set there).
   */
  #lengthSelect() {
    const state = () => this.#ui.state;
    const options = Array.from({ length: 8 }, (_, k) => [String(k + 1), k === 0 ? "×1 (standard)" : `×${k + 1}`]);
    return this.#ui.select(
      ["search", "length"],
      "Search length",
      options,
      (value) => {
        const length = Number(value);
        const rest = { ...(state().search ?? {}) };
        delete rest.length;
        if (length !== 1) state().search = { ...rest, length };
        else if (Object.keys(rest).length === 0 || (Object.keys(rest).length === 1 && rest.method === "robust")) delete state().search;
        else state().search = rest;
      },
      String(state().search?.length ?? 1),
    );
  }

  /**
   * The search method, bound to `search.method`. The core leaves `search` out of a set-up while
   * it holds the defaults (old links stay as they were), so the default (robust) shows when it
   * is absent, and going back to robust removes it again.
   */
  #methodSelect() {
    const state = () => this.#ui.state;
    return this.#ui.select(
      ["search", "method"],
      "Search method",
      [
        ["robust", "robust: restarts + polish"],
        ["paper", "paper: one plain swarm"],
      ],
      (method) => {
        const rest = { ...(state().search ?? {}) };
        delete rest.method;
        if (method === "robust" && Object.keys(rest).length === 0) delete state().search;
        else state().search = { ...rest, method };
      },
      state().search?.method ?? "robust",
    );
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
      h(
        "p",
        { class: "note" },
        "Robust: independent swarms from structured and Latin-hypercube starts, each polished by a bounded pattern search; their spread is each optimum's certificate. Paper: the paper's single PSO, to reproduce its Table 3 as it ran. Search length (robust only): ×N runs every swarm N times as long and lets the study spend N times its budget of evaluations, for N times the time; longer searches miss the best allocation less often (measured on 56 optima against 20× longer searches: ×1 misses 9 by more than 0.5 %, ×2 5, ×4 2, ×8 none; docs/MODEL.md §7).",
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

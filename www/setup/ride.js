// Ride metrics in the study: a_w (ISO 2631-1) and absorbed power (Pradko–Lee) as extra
// indexes (their own e0 search, a weight in the fused objective, a Table 3 row) and as limits
// ("absorbed power ≤ 6 W at the study's road and speed"). Both are setup version 2 fields
// (`extra`, `constraints.ride_limits`); with neither in use the set-up stays version 1, so its
// links and project files read in older builds too.
// One panel of the set-up form (setup-form.js): it builds its inputs through the form's field
// builders (`ui`), which bind each input to one path of the single Setup object.
import { h, replaceChildren } from "../dom.js";
import { EXTRA_INDEXES } from "../format.js";

/** The setup version that first has `extra` and `constraints.ride_limits` (src/setup.rs). */
const VERSION_WITH_RIDE_METRICS = 2;
/** The version of a set-up that uses only the paper's five indexes. */
const VERSION_FIVE = 1;
/** Where a new limit starts: the mobility models' 6 W, and ISO 2631-1's "uncomfortable" 0.8 m/s². */
const DEFAULT_LIMIT = { aw: 0.8, power: 6.0 };
const LIMIT_HINT = { aw: "0 < limit ≤ 100 m/s²", power: "0 < limit ≤ 1e4 W; 6 W is the classic ride limit" };

export class RidePanel {
  #ui;
  #box = h("div", {});

  constructor(ui) {
    this.#ui = ui;
    this.el = this.#ui.panel(
      "Ride metrics in the study",
      h("p", { class: "hint" }, "Add a_w or absorbed power to the paper's five indexes (its own e0 search, a weight in the expert run, a Table 3 row), or hold the optimum to a limit at the study's road and speed."),
      this.#box,
    );
    this.#render();
  }

  /** The chosen extra indexes, their expert weights and the ride limits (empty when unused). */
  #current() {
    const s = this.#ui.state;
    return {
      indexes: [...(s.extra?.indexes ?? [])],
      weights: [...(s.extra?.expert_weights ?? [])],
      limits: [...(s.constraints.ride_limits ?? [])],
    };
  }

  /**
   * Writes the choice back. Unused parts are left out of the set-up altogether (as the core
   * writes them), so a set-up that uses neither is exactly the paper's, version 1.
   */
  #store({ indexes, weights, limits }) {
    const s = this.#ui.state;
    if (indexes.length > 0) s.extra = { indexes, expert_weights: indexes.map((_, k) => weights[k] ?? 0) };
    else delete s.extra;
    if (limits.length > 0) s.constraints.ride_limits = limits;
    else delete s.constraints.ride_limits;
    s.version = indexes.length > 0 || limits.length > 0 ? VERSION_WITH_RIDE_METRICS : VERSION_FIVE;
  }

  #render() {
    this.#ui.dropTargets("extra");
    this.#ui.dropTargets("constraints.ride_limits");
    const { indexes, limits } = this.#current();
    const rows = Object.entries(EXTRA_INDEXES).map(([key, x]) => {
      const k = indexes.indexOf(key);
      const l = limits.findIndex((r) => r.metric === key);
      const asIndex = this.#ui.checkbox(["extra", `use_${key}`], `${x.name} as an extra index`, (on) => {
        const cur = this.#current();
        // Kept in the core's order (a_w, then power), so the same choice gives the same set-up.
        const weight = new Map(cur.indexes.map((name, i) => [name, cur.weights[i] ?? 0]));
        const chosen = new Set(cur.indexes);
        if (on) chosen.add(key);
        else chosen.delete(key);
        const next = Object.keys(EXTRA_INDEXES).filter((name) => chosen.has(name));
        this.#store({ ...cur, indexes: next, weights: next.map((name) => weight.get(name) ?? 0) });
        this.#render();
      });
      asIndex.querySelector("input").checked = k >= 0;
      const limit = this.#ui.checkbox(["constraints", `limit_${key}`], `Limit ${x.short} at the study's road and speed`, (on) => {
        const cur = this.#current();
        const rest = cur.limits.filter((r) => r.metric !== key);
        this.#store({ ...cur, limits: on ? [...rest, { metric: key, max: DEFAULT_LIMIT[key] }] : rest });
        this.#render();
      });
      limit.querySelector("input").checked = l >= 0;
      return h(
        "div",
        { class: "grid" },
        asIndex,
        k >= 0 ? this.#ui.number(["extra", "expert_weights", k], { label: `${x.short} weight in the expert run`, hint: "≥ 0, normalised with the five; 0 = only in the equal-weight run" }) : null,
        limit,
        l >= 0 ? this.#ui.number(["constraints", "ride_limits", l, "max"], { label: `${x.short} at most`, unit: x.unit, hint: LIMIT_HINT[key] }) : null,
      );
    });
    replaceChildren(this.#box, ...rows);
    const whole = h("div", {});
    rows[0].before(whole);
    whole.append(this.#ui.target("extra", whole), this.#ui.target("constraints.ride_limits", whole));
  }
}

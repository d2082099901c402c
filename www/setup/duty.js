// Duty cycle (mission profile): optimise one allocation for several roads and speeds, each a
// share of the mission's time, in place of the single road and speed of the road panel (whose
// seed, band, harmonics and window every condition shares). Off by default: no `duty` in the
// set-up is the paper's single-condition study.
// One panel of the set-up form (setup-form.js): it builds its inputs through the form's field
// builders (`ui`), which bind each input to one path of the single Setup object
// (`duty.conditions[2].speed_kmh`, the core's own field names, so its errors land here).
import { h, replaceChildren } from "../dom.js";
import { fmtFixed, INDEX_NAMES } from "../format.js";

/** Most conditions the core takes (src/duty.rs MAX_CONDITIONS). */
const MAX_CONDITIONS = 16;

/** The road names the core reads in a duty cycle (src/duty.rs, as `--road` takes them). */
const ROADS = [
  ["paved", "GJB paved (calibrated)"],
  ["gobi", "GJB gobi (calibrated)"],
  ["rough", "GJB rough (calibrated)"],
  ["gravel", "GJB gravel (calibrated)"],
  ..."abcdefgh".split("").map((k) => [`iso-${k}`, `ISO 8608 class ${k.toUpperCase()}`]),
];

/** A custom spectrum object (from a duty file or a link) shows as this choice and is kept. */
const CUSTOM = "custom";

export class DutyPanel {
  #ui;
  #box = null;
  #tableBox = null;
  #shareCells = [];
  #note = null;

  constructor(ui) {
    this.#ui = ui;
    // A duty cycle given as its conditions alone (a script, an old file): the core reads the
    // missing rule as its default, and the form shows that default.
    if (ui.state.duty) ui.state.duty = { ...ui.core.default_duty(), ...ui.state.duty };
    this.el = this.#build();
  }

  get #duty() {
    return this.#ui.state.duty ?? null;
  }

  #build() {
    this.#box = h("div", { id: "duty-box" });
    const toggle = this.#ui.checkbox(["duty_on"], "Optimise for a duty cycle (several roads and speeds) instead of the single road and speed above", (on) => {
      if (on) {
        this.#ui.state.duty = structuredClone(this.#ui.memory.duty ?? this.#ui.core.default_duty());
      } else {
        this.#ui.memory.duty = this.#duty;
        delete this.#ui.state.duty;
      }
      this.#render();
    });
    toggle.querySelector("input").checked = this.#duty !== null;
    // Problems with the duty cycle as a whole (combined with extra indexes, say) show here.
    this.#ui.alias("duty", this.#ui.getTarget("duty_on"));
    this.#render();
    return this.#ui.panel(
      "Duty cycle",
      h(
        "p",
        { class: "note" },
        "A mission profile: the study rates every allocation in each condition and optimises the mission's indexes (per index the share-weighted mean, or the worst condition). Constraints must hold in every condition. Seed, band, harmonics and window are the road panel's. Off: the paper's single road and speed.",
      ),
      toggle,
      this.#box,
    );
  }

  #render() {
    this.#ui.dropTargets("duty.");
    this.#shareCells = [];
    const duty = this.#duty;
    if (!duty) {
      replaceChildren(this.#box);
      this.#note = null;
      return;
    }
    this.#tableBox = h("div", { class: "table-wrap", id: "duty-conditions", tabindex: "-1" });
    const body = h("tbody");
    duty.conditions.forEach((c, i) => {
      const at = ["duty", "conditions", i];
      const custom = typeof c.road !== "string";
      const options = custom ? [[CUSTOM, `custom spectrum (${c.road.kind})`], ...ROADS] : ROADS;
      const given = c.road;
      const road = this.#ui.select([...at, "road"], `Condition ${i + 1} road`, options, (v) => {
        this.#duty.conditions[i].road = v === CUSTOM ? given : v;
      }, custom ? CUSTOM : c.road);
      road.classList.add("cell");
      road.querySelector("label").classList.add("sr-only");
      const share = h("td", { class: "num", "data-duty-share": String(i + 1) }, "–");
      this.#shareCells.push(share);
      body.append(
        h(
          "tr",
          {},
          h("th", { scope: "row" }, String(i + 1)),
          h("td", {}, road),
          h("td", {}, this.#ui.number([...at, "speed_kmh"], { label: `Condition ${i + 1} speed`, unit: "km/h", hint: "1 … 150", hideLabel: true })),
          h("td", {}, this.#ui.number([...at, "share"], { label: `Condition ${i + 1} share of time`, hint: "≥ 0", hideLabel: true })),
          share,
          h(
            "td",
            {},
            h("button", { type: "button", class: "small", "aria-label": `Remove condition ${i + 1}`, disabled: duty.conditions.length <= 1, onclick: () => this.#remove(i) }, "✕"),
          ),
        ),
      );
    });
    replaceChildren(
      this.#tableBox,
      h(
        "table",
        { class: "edit-table duty", id: "duty-table" },
        h("caption", {}, "Conditions of the mission; the shares are normalised to sum 1"),
        h(
          "thead",
          {},
          h(
            "tr",
            {},
            ["#", "road", "speed (km/h)", "share", "normalised"].map((t) => h("th", { scope: "col" }, t)),
            h("th", {}, h("span", { class: "sr-only" }, "remove")),
          ),
        ),
        body,
      ),
      h(
        "div",
        { class: "row-actions" },
        h("button", { type: "button", id: "duty-add", disabled: duty.conditions.length >= MAX_CONDITIONS, onclick: () => this.#add() }, "Add condition"),
      ),
    );
    this.#tableBox.append(this.#ui.target("duty.conditions", this.#tableBox));
    duty.conditions.forEach((_, i) => {
      const row = `duty.conditions[${i + 1}]`;
      if (!this.#ui.hasTarget(row)) this.#ui.alias(row, this.#ui.getTarget("duty.conditions"));
    });
    const rules = h(
      "div",
      { class: "grid", id: "duty-aggregate" },
      INDEX_NAMES.map((name, j) =>
        this.#ui.select(["duty", "aggregate", j], name, [
          ["mean", "share-weighted mean"],
          ["worst", "worst condition"],
        ]),
      ),
    );
    rules.append(this.#ui.target("duty.aggregate", rules));
    this.#note = h("p", { class: "note", id: "duty-note", "aria-live": "polite" });
    replaceChildren(
      this.#box,
      this.#tableBox,
      h("h4", {}, "Mission value of each index"),
      h("p", { class: "note" }, "The mean suits the RMS indexes and PI5; PI2 is a maximum over time, so its default is the worst condition (a mean of maxima is not the mission's maximum)."),
      rules,
      this.#note,
    );
  }

  #add() {
    const conds = this.#duty.conditions;
    const last = conds[conds.length - 1];
    conds.push({ road: typeof last?.road === "string" ? last.road : "gobi", speed_kmh: last?.speed_kmh ?? 50, share: last?.share ?? 0.1 });
    this.#render();
    this.#ui.changed();
  }

  #remove(i) {
    this.#duty.conditions.splice(i, 1);
    this.#render();
    this.#tableBox.focus();
    this.#ui.changed();
  }

  /** Called by the form after each validation, with setup_info (null while the set-up is invalid). */
  afterValidate(info) {
    const shares = info?.duty_shares ?? null;
    this.#shareCells.forEach((td, i) => (td.textContent = shares ? `${fmtFixed(100 * shares.share[i], 1)} %` : "–"));
    if (!this.#note) return;
    if (!shares) {
      this.#note.textContent = "";
      return;
    }
    const sum = this.#duty.conditions.reduce((a, c) => a + c.share, 0);
    this.#note.replaceChildren(
      `${this.#duty.conditions.length} condition${this.#duty.conditions.length === 1 ? "" : "s"}: each allocation costs as many steady evaluations.`,
      shares.normalised ? h("strong", { class: "normalised" }, ` The shares summed to ${fmtFixed(sum, 4)}, not 1, and were normalised.`) : "",
    );
  }
}

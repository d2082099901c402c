// The set-up panels. The whole set-up lives in ONE plain object with exactly the shape of the
// core's `Setup` (src/setup.rs, SI units, unit suffixes in the names); every input reads from
// and writes to one path in it. getSetup()/setSetup() at the bottom are the only way in or
// out, so URL sharing, autosave or project files can build on them without knowing the form.
//
// Validation is the core's: validate_setup() names the failing field as a dotted path with
// 1-based indexes (`vehicle.wheels[3].mass_kg`), and that path is each input's data-field.
// Only what the core cannot see is checked here: text that is not a number where a whole
// number is needed (the core would get no value at all).
//
// This file holds the form itself (state, field builders, validation, errors); each panel is
// a small module in www/setup/ that builds its inputs through the builders (`ui` below).
import { h, replaceChildren } from "./dom.js";
import { DesignPanel } from "./setup/design.js";
import { DutyPanel } from "./setup/duty.js";
import { PsoPanel } from "./setup/pso.js";
import { RidePanel } from "./setup/ride.js";
import { RoadPanel } from "./setup/road.js";
import { StudyPanel } from "./setup/study.js";
import { VehiclePanel } from "./setup/vehicle.js";
import { WeightsPanel } from "./setup/weights.js";
import { fieldName, idFor } from "./setup/paths.js";

export { fieldName };

function getAt(obj, path) {
  return path.reduce((o, k) => (o == null ? undefined : o[k]), obj);
}

function setAt(obj, path, value) {
  const last = path[path.length - 1];
  getAt(obj, path.slice(0, -1))[last] = value;
}

const isPlain = (v) => v !== null && typeof v === "object" && !Array.isArray(v);

/**
 * Fills what `obj` leaves out from `defaults` (the core reads missing fields as defaults too).
 * Arrays, nulls and tagged enums (objects with a `kind`) are taken whole, never merged.
 */
function withDefaults(defaults, obj) {
  if (!isPlain(defaults) || !isPlain(obj) || "kind" in obj) return structuredClone(obj);
  const out = structuredClone(defaults);
  for (const [k, v] of Object.entries(obj)) {
    out[k] = k in defaults ? withDefaults(defaults[k], v) : structuredClone(v);
  }
  return out;
}

let idCounter = 0;

export class SetupForm {
  #core;
  #defaults;
  #state;
  #root;
  #fields;
  /** Inputs and containers by core field name, for placing errors. */
  #targets = new Map();
  /** Input problems the core cannot see, by field name. */
  #local = new Map();
  /** Values of the variants not currently chosen, so switching back restores them. */
  #memory = { spectrum: {}, custom: null, travel: 0.1, duty: null };
  #coreError = null;
  #validateTimer = null;
  #listeners = [];
  #summary;
  #disabled = false;
  #weights = null;
  #duty = null;
  /** What the panels (www/setup/*.js) build with: the field builders, bound to this form. */
  #ui = (() => {
    const form = this;
    return {
      get core() {
        return form.#core;
      },
      get defaults() {
        return form.#defaults;
      },
      get state() {
        return form.#state;
      },
      get memory() {
        return form.#memory;
      },
      get local() {
        return form.#local;
      },
      number: (path, spec) => form.#number(path, spec),
      checkbox: (path, label, onToggle) => form.#checkbox(path, label, onToggle),
      select: (path, label, options, onPick, current) => form.#select(path, label, options, onPick, current),
      panel: (title, ...content) => form.#panel(title, ...content),
      target: (field, el, input) => form.#target(field, el, input),
      /** Errors for `field` show where `target` (another field's) shows them. */
      alias: (field, target) => form.#targets.set(field, target),
      hasTarget: (field) => form.#targets.has(field),
      getTarget: (field) => form.#targets.get(field),
      dropTargets: (prefix) => form.#dropTargets(prefix),
      /** An input changed the state: validate soon. */
      changed: () => form.#scheduleValidate(),
    };
  })();

  /**
   * @param {HTMLElement} root  container to build into
   * @param {object} core       {default_setup, validate_setup, setup_info} from the wasm module
   * @param {HTMLElement} summary  element that lists the current problem (near the Run button)
   */
  constructor(root, core, summary) {
    this.#core = core;
    this.#root = root;
    this.#summary = summary;
    this.#defaults = core.default_setup();
    this.#state = structuredClone(this.#defaults);
    this.#build();
    this.#validateNow();
  }

  getSetup() {
    return structuredClone(this.#state);
  }

  setSetup(obj) {
    this.#state = withDefaults(this.#defaults, obj);
    this.#local.clear();
    this.#build();
    this.#validateNow();
  }

  defaults() {
    return structuredClone(this.#defaults);
  }

  /** `cb({setup, error, info})` after every validated change; `info` is setup_info or null. */
  onChange(cb) {
    this.#listeners.push(cb);
  }

  /** The current problem ({field, message}) or null. */
  get error() {
    const [field, message] = this.#local.entries().next().value ?? [];
    return field ? { field, message } : this.#coreError;
  }

  setDisabled(disabled) {
    this.#disabled = disabled;
    this.#fields.disabled = disabled;
  }

  /** Moves focus to the input the current error names (for the summary's link). */
  focusError() {
    const e = this.error;
    const t = e && this.#targetFor(e.field);
    const input = t?.input ?? t?.el.querySelector("input, select");
    if (input) {
      input.closest("details")?.setAttribute("open", "");
      input.focus();
    }
  }

  // ------------------------------------------------------------------ building ---

  #build() {
    this.#targets.clear();
    this.#fields = h("fieldset", { class: "setup-fields", disabled: this.#disabled }, h("legend", { class: "sr-only" }, "Set-up"));
    this.#weights = new WeightsPanel(this.#ui);
    this.#duty = new DutyPanel(this.#ui);
    this.#fields.append(
      new VehiclePanel(this.#ui).el,
      new RoadPanel(this.#ui).el,
      this.#duty.el,
      new DesignPanel(this.#ui).el,
      new PsoPanel(this.#ui).el,
      this.#weights.el,
      new RidePanel(this.#ui).el,
      new StudyPanel(this.#ui).el,
    );
    replaceChildren(this.#root, this.#fields);
  }

  #panel(title, ...content) {
    const id = `panel-${++idCounter}`;
    return h("section", { class: "panel", "aria-labelledby": id }, h("h3", { id }, title), ...content);
  }

  /** Registers an element as where errors for `field` show; returns its error element. */
  #target(field, el, input = null) {
    const id = input ? `${input.id}-err` : `${el.id || idFor([field])}-err`;
    const err = h("p", { class: "field-error", id, hidden: true });
    this.#targets.set(field, { el, input, err });
    return err;
  }

  /**
   * A labelled numeric input bound to `path`.
   * spec: {label, unit, hint, int?, min?, max?, step?, note?, hideLabel?}
   */
  #number(path, spec) {
    const id = idFor(path);
    const field = fieldName(path);
    const input = h("input", {
      id,
      type: "number",
      inputmode: spec.int ? "numeric" : "decimal",
      step: spec.step ?? (spec.int ? "1" : "any"),
      min: spec.min,
      max: spec.max,
      "data-field": field,
      "aria-describedby": `${id}-hint ${id}-err`,
    });
    input.value = String(getAt(this.#state, path));
    input.addEventListener("input", () => this.#onNumber(path, input, spec));
    const wrap = h(
      "div",
      { class: spec.hideLabel ? "field cell" : "field" },
      h(
        "label",
        { for: id, class: spec.hideLabel ? "sr-only" : null },
        spec.label,
        spec.unit ? h("span", { class: "unit" }, ` (${spec.unit})`) : null,
      ),
      input,
      h("small", { class: spec.hideLabel ? "sr-only" : "hint", id: `${id}-hint` }, spec.hint ?? ""),
    );
    wrap.append(this.#target(field, wrap, input));
    if (spec.note) wrap.append(h("small", { class: "note" }, spec.note));
    return wrap;
  }

  #onNumber(path, input, spec) {
    const field = fieldName(path);
    const text = input.value.trim();
    const v = text === "" ? NaN : Number(text);
    if (spec.int) {
      if (!Number.isSafeInteger(v) || v < 0 || (spec.maxInt && v > spec.maxInt)) {
        this.#local.set(field, `must be a whole number${spec.maxInt ? ` from 0 to ${spec.maxInt}` : ""}`);
        this.#scheduleValidate();
        return;
      }
    }
    this.#local.delete(field);
    // Floats pass through even when empty (NaN): the core names the field and the range.
    setAt(this.#state, path, v);
    this.#scheduleValidate();
  }

  #checkbox(path, label, onToggle) {
    const id = idFor(path);
    const input = h("input", { id, type: "checkbox", "data-field": fieldName(path) });
    input.checked = Boolean(getAt(this.#state, path));
    input.addEventListener("change", () => {
      if (onToggle) onToggle(input.checked);
      else setAt(this.#state, path, input.checked);
      this.#scheduleValidate();
    });
    const wrap = h("div", { class: "field check" }, input, h("label", { for: id }, label));
    wrap.append(this.#target(fieldName(path), wrap, input));
    return wrap;
  }

  #select(path, label, options, onPick, current) {
    const id = idFor(path);
    const select = h("select", { id, "data-field": fieldName(path) });
    for (const [value, text] of options) select.append(h("option", { value }, text));
    select.value = current ?? getAt(this.#state, path);
    select.addEventListener("change", () => {
      if (onPick) onPick(select.value);
      else setAt(this.#state, path, select.value);
      this.#scheduleValidate();
    });
    const wrap = h("div", { class: "field" }, h("label", { for: id }, label), select);
    wrap.append(this.#target(fieldName(path), wrap, select));
    return wrap;
  }

  /** Forgets the error targets and local problems under `prefix` (before a part is rebuilt). */
  #dropTargets(prefix) {
    for (const k of [...this.#targets.keys()]) if (k.startsWith(prefix)) this.#targets.delete(k);
    for (const k of [...this.#local.keys()]) if (k.startsWith(prefix)) this.#local.delete(k);
  }

  // ---------------------------------------------------------------- validation ---

  #scheduleValidate() {
    clearTimeout(this.#validateTimer);
    this.#validateTimer = setTimeout(() => this.#validateNow(), 120);
  }

  #validateNow() {
    clearTimeout(this.#validateTimer);
    this.#coreError = this.#core.validate_setup(this.#state) ?? null;
    this.#showErrors();
    this.#weights.afterValidate();
    let info = null;
    if (!this.error) {
      try {
        info = this.#core.setup_info(this.#state);
      } catch (e) {
        this.#coreError = { field: e?.field ?? "setup", message: String(e?.message ?? e) };
        this.#showErrors();
      }
    }
    this.#duty.afterValidate(info);
    const detail = { setup: this.getSetup(), error: this.error, info };
    for (const cb of this.#listeners) cb(detail);
  }

  /** Finds where `field` shows: itself, else its nearest registered parent path. */
  #targetFor(field) {
    let f = field;
    while (f) {
      const t = this.#targets.get(f);
      if (t) return t;
      const cut = Math.max(f.lastIndexOf("."), f.lastIndexOf("["));
      f = cut > 0 ? f.slice(0, cut) : "";
    }
    return null;
  }

  #showErrors() {
    for (const t of this.#targets.values()) {
      t.err.hidden = true;
      t.err.textContent = "";
      t.input?.removeAttribute("aria-invalid");
      t.el.classList.remove("invalid");
    }
    const problems = [...this.#local.entries()].map(([field, message]) => ({ field, message }));
    if (this.#coreError && !problems.some((p) => p.field === this.#coreError.field)) problems.push(this.#coreError);
    for (const p of problems) {
      const t = this.#targetFor(p.field);
      if (!t) continue;
      t.err.hidden = false;
      t.err.textContent = t.err.textContent ? `${t.err.textContent} ${p.message}` : p.message;
      t.input?.setAttribute("aria-invalid", "true");
      t.el.classList.add("invalid");
    }
    const first = problems[0];
    if (this.#summary) {
      if (first) {
        this.#summary.hidden = false;
        this.#summary.replaceChildren(
          "Fix the set-up before running: ",
          h("button", { type: "button", class: "link", onclick: () => this.focusError() }, first.field),
          ` ${first.message}`,
        );
      } else {
        this.#summary.hidden = true;
        this.#summary.replaceChildren();
      }
    }
  }
}

// ------------------------------------------------------------ the single pair ---

let mounted = null;

/** Builds the form into `root` (once per page). */
export function mountSetupForm(root, core, summary) {
  mounted = new SetupForm(root, core, summary);
  return mounted;
}

/** The whole set-up as a fresh plain object in the core's Setup schema. */
export function getSetup() {
  return mounted.getSetup();
}

/** Replaces the whole set-up (missing fields take the defaults) and redraws the form. */
export function setSetup(obj) {
  mounted.setSetup(obj);
}

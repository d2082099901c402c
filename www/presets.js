// Named weight presets: two built in ("Equal", "Paper experts (Table 2)") and the user's own,
// kept in localStorage and exported to / imported from a small JSON file. A preset is a
// name and either an expert table (the expert run then uses its mean) or one custom weight
// vector, exactly the two ways the set-up's `weights` can drive the expert run.
//
// Presets read back from storage or from a file are untrusted: each is shape-checked here
// (the JS structure) and then held to the core's own weight rules through validate_setup on
// a set-up that carries those weights, so a preset that could not be applied is never kept.
// Names are shown through text nodes only.
import { downloadBlob, h, readFileText, replaceChildren } from "./dom.js";
import { readItem, removeItem, writeItem } from "./storage.js";

export const PRESETS_KEY = "trackride.presets.v1";
/** Where stored presets that could not be read are moved, so saving new ones loses nothing. */
export const PRESETS_REJECTED_KEY = "trackride.presets.v1.rejected";
export const PRESETS_FORMAT = "trackride-weight-presets";
export const PRESETS_SCHEMA = 1;
const MAX_PRESETS = 100;
const MAX_NAME = 60;
const MAX_FILE_BYTES = 1024 * 1024;

const isPlain = (v) => v !== null && typeof v === "object" && !Array.isArray(v);
const isRow = (r) => Array.isArray(r) && r.length === 5 && r.every((x) => typeof x === "number" && Number.isFinite(x));

/**
 * Checks one preset (`where` names it in messages, e.g. `presets[3]`) and returns a clean
 * copy `{name, expert_table}` or `{name, custom}`; throws {field, message}.
 */
export function checkPreset(core, defaults, p, where) {
  const fail = (field, message) => {
    throw { field: field ? `${where}.${field}` : where, message };
  };
  if (!isPlain(p)) fail("", "must be an object with a name and an expert_table or a custom weight vector");
  for (const k of Object.keys(p)) {
    if (!["name", "expert_table", "custom"].includes(k)) fail(k.slice(0, 40), "is not part of a weight preset (it holds name, and expert_table or custom)");
  }
  if (typeof p.name !== "string" || p.name.trim() === "" || p.name.trim().length > MAX_NAME) {
    fail("name", `must be a name of 1 to ${MAX_NAME} characters`);
  }
  const hasTable = p.expert_table !== undefined && p.expert_table !== null;
  const hasCustom = p.custom !== undefined && p.custom !== null;
  if (hasTable === hasCustom) fail("", "needs exactly one of expert_table (rows of five weights) or custom (five weights)");
  if (hasTable) {
    if (!Array.isArray(p.expert_table)) fail("expert_table", "must be a list of rows of five weights");
    p.expert_table.forEach((row, e) => {
      if (!isRow(row)) fail(`expert_table[${e + 1}]`, "must be a row of five numbers (PI1..PI5)");
    });
  } else if (!isRow(p.custom)) {
    fail("custom", "must be five numbers (PI1..PI5)");
  }
  const weights = { expert_table: hasTable ? p.expert_table : defaults.weights.expert_table, custom: hasCustom ? p.custom : null };
  const err = core.validate_setup({ ...defaults, weights });
  if (err) {
    // The core names `weights.expert_table[2][3]`; here that is this preset's field.
    const field = String(err.field).startsWith("weights.") ? String(err.field).slice("weights.".length) : "";
    fail(field, String(err.message));
  }
  const name = p.name.trim();
  return hasTable ? { name, expert_table: structuredClone(p.expert_table) } : { name, custom: [...p.custom] };
}

/** Checks a whole presets document (a file, or what storage holds); throws {field, message}. */
export function checkPresetsFile(core, defaults, doc, builtinNames) {
  if (!isPlain(doc)) throw { field: "file", message: `must be a JSON object holding a ${PRESETS_FORMAT} file` };
  if (doc.format !== PRESETS_FORMAT) throw { field: "format", message: `must be "${PRESETS_FORMAT}": this is not a trackride weight-presets file` };
  if (doc.schema !== PRESETS_SCHEMA) throw { field: "schema", message: `this build reads schema ${PRESETS_SCHEMA}, got ${JSON.stringify(doc.schema)?.slice(0, 20)}` };
  for (const k of Object.keys(doc)) {
    if (!["format", "schema", "presets"].includes(k)) throw { field: k.slice(0, 40), message: "is not part of a weight-presets file (it holds format, schema and presets)" };
  }
  if (!Array.isArray(doc.presets)) throw { field: "presets", message: "must be a list of presets" };
  if (doc.presets.length > MAX_PRESETS) throw { field: "presets", message: `holds ${doc.presets.length} presets; the limit is ${MAX_PRESETS}` };
  const out = [];
  doc.presets.forEach((p, i) => {
    const clean = checkPreset(core, defaults, p, `presets[${i + 1}]`);
    if (builtinNames.includes(clean.name)) throw { field: `presets[${i + 1}].name`, message: `"${clean.name}" is the name of a built-in preset` };
    // A later preset of the same name wins, as when saving one.
    const at = out.findIndex((q) => q.name === clean.name);
    if (at >= 0) out.splice(at, 1);
    out.push(clean);
  });
  return out;
}

export class Presets {
  #core;
  #form;
  #defaults;
  #builtins;
  #mine = [];
  #select;
  #apply;
  #remove;
  #name;
  #status;
  #busy = false;

  /**
   * @param {HTMLElement} root   container to build into
   * @param {{core: object, form: {getSetup, setSetup, error}, notices: import("./notices.js").Notices}} deps
   */
  constructor(root, { core, form, notices }) {
    this.#core = core;
    this.#form = form;
    this.#defaults = form.defaults();
    this.#builtins = [
      { name: "Equal", custom: [0.2, 0.2, 0.2, 0.2, 0.2], builtin: true },
      { name: "Paper experts (Table 2)", expert_table: this.#defaults.weights.expert_table, builtin: true },
    ];
    this.#load(notices);
    this.#build(root);
  }

  /** While a study runs the set-up is locked, so applying a preset waits. */
  setBusy(busy) {
    this.#busy = busy;
    this.#apply.disabled = busy;
  }

  /** The user's presets (clean copies), for tests and export. */
  list() {
    return structuredClone(this.#mine);
  }

  #builtinNames() {
    return this.#builtins.map((p) => p.name);
  }

  #load(notices) {
    const text = readItem(PRESETS_KEY);
    if (text === null) return;
    try {
      this.#mine = checkPresetsFile(this.#core, this.#defaults, JSON.parse(text), this.#builtinNames());
    } catch (e) {
      writeItem(PRESETS_REJECTED_KEY, text);
      removeItem(PRESETS_KEY);
      const where = e?.field ? `${e.field}: ` : "";
      notices.show("presets", `Your saved weight presets could not be read (${where}${e?.message ?? e}); they are not shown, and the stored copy was kept aside.`, { kind: "error" });
    }
  }

  #store() {
    const doc = { format: PRESETS_FORMAT, schema: PRESETS_SCHEMA, presets: this.#mine };
    return writeItem(PRESETS_KEY, JSON.stringify(doc));
  }

  #build(root) {
    this.#select = h("select", { id: "preset-select" });
    this.#apply = h("button", { type: "button", id: "preset-apply", onclick: () => this.#applySelected() }, "Apply");
    this.#remove = h("button", { type: "button", id: "preset-delete", onclick: () => this.#deleteSelected() }, "Delete");
    this.#name = h("input", { id: "preset-name", type: "text", maxlength: String(MAX_NAME), autocomplete: "off" });
    const importInput = h("input", { id: "presets-import", type: "file", accept: ".json,application/json" });
    importInput.addEventListener("change", async () => {
      const file = importInput.files?.[0];
      importInput.value = "";
      if (file) await this.#import(file);
    });
    this.#status = h("p", { class: "note", id: "presets-status", "aria-live": "polite" });
    this.#select.addEventListener("change", () => this.#syncButtons());
    replaceChildren(
      root,
      h("p", { class: "note" }, "Apply a set of weights to the Weights panel, or keep your own under a name (saved in this browser)."),
      h(
        "div",
        { class: "preset-row" },
        h("div", { class: "field" }, h("label", { for: "preset-select" }, "Preset"), this.#select),
        this.#apply,
        this.#remove,
      ),
      h(
        "div",
        { class: "preset-row" },
        h("div", { class: "field" }, h("label", { for: "preset-name" }, "Name for the current weights"), this.#name),
        h("button", { type: "button", id: "preset-save", onclick: () => this.#saveCurrent() }, "Save as preset"),
      ),
      h(
        "div",
        { class: "preset-row" },
        h("button", { type: "button", id: "presets-export", onclick: () => this.#export() }, "Export my presets"),
        h("div", { class: "field" }, h("label", { for: "presets-import" }, "Import presets (JSON)"), importInput),
      ),
      this.#status,
    );
    this.#fill();
  }

  #fill(selected = null) {
    const keep = selected ?? this.#select.value;
    const group = (label, list, prefix) =>
      h(
        "optgroup",
        { label },
        list.map((p, i) => h("option", { value: `${prefix}${i}` }, `${p.name} (${p.custom ? "custom weights" : `${p.expert_table.length} expert${p.expert_table.length === 1 ? "" : "s"}`})`)),
      );
    replaceChildren(this.#select, group("Built in", this.#builtins, "b"), this.#mine.length ? group("Yours", this.#mine, "u") : null);
    if ([...this.#select.options].some((o) => o.value === keep)) this.#select.value = keep;
    this.#syncButtons();
  }

  #selected() {
    const v = this.#select.value;
    const i = Number(v.slice(1));
    return v.startsWith("u") ? this.#mine[i] : this.#builtins[i];
  }

  #syncButtons() {
    this.#remove.disabled = !this.#select.value.startsWith("u");
    this.#apply.disabled = this.#busy;
  }

  #say(text) {
    this.#status.textContent = text;
  }

  #applySelected() {
    const p = this.#selected();
    if (!p || this.#busy) return;
    const setup = this.#form.getSetup();
    // As a link's `e=` does: a table replaces the table and clears any custom vector.
    setup.weights = p.custom ? { expert_table: setup.weights.expert_table, custom: [...p.custom] } : { expert_table: structuredClone(p.expert_table), custom: null };
    this.#form.setSetup(setup);
    this.#say(`Applied “${p.name}” to the weights.`);
  }

  #deleteSelected() {
    const v = this.#select.value;
    if (!v.startsWith("u")) return;
    const [p] = this.#mine.splice(Number(v.slice(1)), 1);
    this.#store();
    this.#fill("b0");
    this.#say(`Deleted “${p.name}”.`);
  }

  #saveCurrent() {
    const name = this.#name.value.trim();
    const w = this.#form.getSetup().weights;
    const candidate = w.custom ? { name, custom: w.custom } : { name, expert_table: w.expert_table };
    let clean;
    try {
      if (this.#builtinNames().includes(name)) throw { field: "name", message: `“${name}” is a built-in preset; choose another name` };
      clean = checkPreset(this.#core, this.#defaults, candidate, "preset");
    } catch (e) {
      this.#say(`Not saved: ${e.field}: ${e.message}`);
      return;
    }
    const at = this.#mine.findIndex((q) => q.name === clean.name);
    if (at >= 0) this.#mine[at] = clean;
    else if (this.#mine.length >= MAX_PRESETS) {
      this.#say(`Not saved: you already keep ${MAX_PRESETS} presets; delete one first.`);
      return;
    } else this.#mine.push(clean);
    const stored = this.#store();
    this.#fill(`u${this.#mine.indexOf(clean)}`);
    this.#name.value = "";
    const kind = clean.custom ? "custom weights" : "the expert table";
    this.#say(stored ? `Saved “${clean.name}” (${kind}).` : `Kept “${clean.name}” for this visit only: this browser does not allow saving it.`);
  }

  #export() {
    if (this.#mine.length === 0) {
      this.#say("You have no presets of your own to export yet: save one first.");
      return;
    }
    const doc = { format: PRESETS_FORMAT, schema: PRESETS_SCHEMA, presets: this.#mine };
    downloadBlob(new Blob([`${JSON.stringify(doc, null, 2)}\n`], { type: "application/json" }), "trackride-weight-presets.json");
    this.#say(`Exported ${this.#mine.length} preset${this.#mine.length === 1 ? "" : "s"}.`);
  }

  async #import(file) {
    let incoming;
    try {
      const text = await readFileText(file, MAX_FILE_BYTES);
      let doc;
      try {
        doc = JSON.parse(text);
      } catch (e) {
        throw { field: "file", message: `is not valid JSON (${String(e?.message ?? e).slice(0, 80)})` };
      }
      incoming = checkPresetsFile(this.#core, this.#defaults, doc, this.#builtinNames());
    } catch (e) {
      this.#say(`Nothing imported from “${file.name.slice(0, 60)}”: ${e?.field ?? "file"}: ${e?.message ?? e}`);
      return;
    }
    let replaced = 0;
    const merged = [...this.#mine];
    for (const p of incoming) {
      const at = merged.findIndex((q) => q.name === p.name);
      if (at >= 0) {
        merged[at] = p;
        replaced += 1;
      } else merged.push(p);
    }
    if (merged.length > MAX_PRESETS) {
      this.#say(`Nothing imported: together with yours that makes ${merged.length} presets; the limit is ${MAX_PRESETS}.`);
      return;
    }
    this.#mine = merged;
    this.#store();
    this.#fill();
    this.#say(`Imported ${incoming.length} preset${incoming.length === 1 ? "" : "s"}${replaced ? ` (${replaced} replaced yours of the same name)` : ""}.`);
  }
}

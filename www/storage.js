// Local persistence: a thin, never-throwing wrapper over localStorage, and the set-up's
// autosave. Storage can be missing or refused (private modes, a full quota, a browser
// setting): every call here then degrades to "not saved" and says so once, instead of
// breaking the page.
//
// The autosave is stored as a project file (the core's project_file / read_project_file),
// so a restore goes through the same strict, versioned decoder as an imported file: a value
// written by an older or newer build, or edited by hand, is refused with a named field
// rather than half-applied. The key carries its own version too.

export const AUTOSAVE_KEY = "trackride.setup.v1";
/** Where a stored set-up that could not be restored is moved, so it is not lost. */
export const REJECTED_KEY = "trackride.setup.v1.rejected";

/** localStorage if this page may use it, else null (reading the property itself can throw). */
function store() {
  try {
    const s = window.localStorage;
    return s ?? null;
  } catch {
    return null;
  }
}

export function readItem(key) {
  try {
    return store()?.getItem(key) ?? null;
  } catch {
    return null;
  }
}

/** True when the value was written. */
export function writeItem(key, value) {
  try {
    const s = store();
    if (!s) return false;
    s.setItem(key, value);
    return true;
  } catch {
    return false;
  }
}

export function removeItem(key) {
  try {
    store()?.removeItem(key);
  } catch {
    // Nothing to do: an item that cannot be removed cannot be read either.
  }
}

/**
 * The autosaved set-up: `{setup}` when there is a valid one, `{error}` ({field, message})
 * when one was stored but cannot be used (it is then moved to REJECTED_KEY), or `{}`.
 */
export function restoreSetup(core) {
  const text = readItem(AUTOSAVE_KEY);
  if (text === null) return {};
  try {
    const { setup } = core.read_project_file(text);
    return { setup };
  } catch (e) {
    writeItem(REJECTED_KEY, text);
    removeItem(AUTOSAVE_KEY);
    return { error: { field: e?.field ?? "autosave", message: String(e?.message ?? e) } };
  }
}

/**
 * Saves the set-up a moment after the last valid change (typing in a field fires many), and
 * at once when the page is hidden or closed: then `snapshot()` is saved if it is valid, since
 * the form validates on a short delay and the last edit may not have reported yet.
 * `onFail()` is called once if the browser refuses to store it.
 */
export class Autosave {
  #core;
  #snapshot;
  #timer = null;
  #pending = null;
  #failed = false;
  onFail = () => {};

  constructor(core, snapshot, delayMs = 250) {
    this.#core = core;
    this.#snapshot = snapshot;
    this.delayMs = delayMs;
    const flush = () => this.flush();
    addEventListener("pagehide", flush);
    document.addEventListener("visibilitychange", () => {
      if (document.visibilityState === "hidden") flush();
    });
  }

  /** Schedules saving `setup` (the caller passes only valid set-ups). */
  schedule(setup) {
    this.#pending = setup;
    clearTimeout(this.#timer);
    this.#timer = setTimeout(() => this.flush(), this.delayMs);
  }

  /** Saves now: the scheduled set-up, else the current one. */
  flush() {
    clearTimeout(this.#timer);
    this.#timer = null;
    const setup = this.#pending ?? this.#snapshot();
    this.#pending = null;
    let text;
    try {
      // project_file validates: an invalid set-up is not saved (the last valid one stays).
      text = this.#core.project_file(setup, null);
    } catch {
      return;
    }
    if (!writeItem(AUTOSAVE_KEY, text) && !this.#failed) {
      this.#failed = true;
      this.onFail();
    }
  }
}

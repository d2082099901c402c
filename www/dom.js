// Tiny DOM helpers. Text always goes in through textContent / text nodes, never innerHTML,
// so nothing a user types or a report carries can become markup.

/**
 * Creates an element. `props`: `class`, `text`, `on<event>` listeners, boolean or string
 * attributes (`true` sets an empty attribute, `false`/`null` skips it). Children may be
 * nodes, strings (as text) or nested arrays; null/undefined/false are skipped.
 */
export function h(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (v == null || v === false) continue;
    if (k === "class") e.className = v;
    else if (k === "text") e.textContent = String(v);
    else if (k.startsWith("on") && typeof v === "function") e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  append(e, children);
  return e;
}

function append(parent, children) {
  for (const c of children) {
    if (c == null || c === false) continue;
    if (Array.isArray(c)) append(parent, c);
    else parent.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
}

/** Replaces every child of `parent`. */
export function replaceChildren(parent, ...children) {
  parent.replaceChildren();
  append(parent, children);
}

/** Runs `fn` at most once per `ms`, always with the latest call's arguments, trailing edge. */
export function throttle(fn, ms) {
  let timer = null;
  let last = 0;
  let args = null;
  const fire = () => {
    timer = null;
    last = performance.now();
    fn(...args);
  };
  const call = (...a) => {
    args = a;
    if (timer !== null) return;
    timer = setTimeout(fire, Math.max(0, last + ms - performance.now()));
  };
  call.flush = () => {
    if (timer !== null) {
      clearTimeout(timer);
      fire();
    }
  };
  call.cancel = () => {
    if (timer !== null) clearTimeout(timer);
    timer = null;
  };
  return call;
}

/**
 * Resolves in a task of its own: what the caller did before it is styled and laid out at the
 * end of the caller's task, what it does after in a later one. It waits for no frame, so a
 * page that draws none (hidden, or throttled) goes on at once.
 */
export function nextTask() {
  return new Promise((resolve) => {
    const channel = new MessageChannel();
    channel.port1.onmessage = () => {
      channel.port1.close();
      resolve();
    };
    channel.port2.postMessage(0);
  });
}

/**
 * Resolves in a task of its own right after the next frame, so what the caller changed before
 * it has been styled, laid out and painted in that frame, apart from what it does after. A
 * page may draw no frames (hidden, occluded or throttled): the wait then ends in the next task
 * when the page is or becomes hidden, and after `maxWaitMs` in any case, since what waits here
 * (a finished study's end) must not wait for ever; the frame only spreads its cost.
 */
export function afterNextFrame(maxWaitMs = 250) {
  return new Promise((resolve) => {
    let waiting = true;
    let timer = 0;
    const finish = () => {
      if (!waiting) return;
      waiting = false;
      clearTimeout(timer);
      document.removeEventListener("visibilitychange", onHide);
      nextTask().then(resolve);
    };
    const onHide = () => {
      if (document.hidden) finish();
    };
    if (document.hidden) return finish();
    document.addEventListener("visibilitychange", onHide);
    timer = setTimeout(finish, maxWaitMs);
    requestAnimationFrame(finish);
  });
}

/**
 * A queue that runs one piece of work per frame, in a task of its own right after the frame,
 * so no single task blocks the page long and no frame has to lay out and paint what several
 * pieces changed at once. A hidden page draws no frames: there the pieces run back to back.
 */
export class TaskQueue {
  #pending = new Map();
  #scheduled = false;
  #waitingForFrame = false;
  #channel = new MessageChannel();

  constructor() {
    this.#channel.port1.onmessage = () => this.#runOne();
    // A page hidden while a piece waits for a frame would wait until it is shown again.
    document.addEventListener("visibilitychange", () => {
      if (document.hidden && this.#waitingForFrame) this.#post();
    });
  }

  /** Queues `fn` under `key`; a later call with the same key replaces a still-pending one. */
  add(key, fn) {
    this.#pending.delete(key);
    this.#pending.set(key, fn);
    this.#kick();
  }

  clear() {
    this.#pending.clear();
  }

  #kick() {
    if (this.#scheduled || this.#pending.size === 0) return;
    this.#scheduled = true;
    if (document.hidden) {
      this.#post();
      return;
    }
    this.#waitingForFrame = true;
    requestAnimationFrame(() => {
      if (this.#waitingForFrame) this.#post();
    });
  }

  #post() {
    this.#waitingForFrame = false;
    this.#channel.port2.postMessage(0);
  }

  #runOne() {
    this.#scheduled = false;
    const first = this.#pending.entries().next();
    if (first.done) return;
    const [key, fn] = first.value;
    this.#pending.delete(key);
    const start = performance.now();
    try {
      fn();
    } finally {
      // A User Timing entry per piece, so a trace or scripts/bench-web (BENCH_VERBOSE) can
      // name the piece a long task ran. Observers and traces receive it as it is made; the
      // page's own timeline drops it at once, so a page open for days does not pile them up.
      const name = `results: ${key}`;
      performance.measure(name, { start });
      performance.clearMeasures(name);
      this.#kick();
    }
  }
}

/**
 * Saves `blob` as a file named `fileName` through a temporary Blob URL (no server round trip,
 * works offline). The URL is revoked a little later: some browsers read it after click().
 */
export function downloadBlob(blob, fileName) {
  const url = URL.createObjectURL(blob);
  const a = h("a", { href: url, download: fileName, class: "sr-only" });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/** Reads a user-chosen file as text, refusing anything over `maxBytes` before reading it. */
export async function readFileText(file, maxBytes) {
  if (file.size > maxBytes) {
    throw { field: "file", message: `is too large: ${file.size} bytes; the limit is ${maxBytes} bytes` };
  }
  return file.text();
}

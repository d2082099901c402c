// A pool of module workers, each with its own wasm instance (see worker.js). The main thread
// only queues tasks here; the pool hands each worker at most DEPTH tasks at a time, so a
// worker finds its next task waiting when it finishes one instead of idling for a round trip.
//
// Errors are typed (errors.js): a task the core refuses rejects with InputProblem; a worker
// that throws, dies or reports a fault is terminated and replaced, and the task it was running
// is retried once on the fresh worker (the other tasks it held are re-queued without penalty);
// a second failure of the same task rejects it with Fault.
// Time budgets: every task carries one (budgets.js). A worker works through its tasks in
// order, so the task at the head of its queue is the one running, timed from when it reached
// the head. Past its budget the worker is terminated, the task rejects with BudgetExceeded
// (not retried: the same input would run as long again) and the worker's other tasks go back
// to the queue for a fresh worker.
// terminate() stops every worker at once (cancel); the pool re-spawns lazily on the next task.
// Test hooks: injectFault() makes a task crash, fail or stall inside its worker; killWorker()
// terminates a busy worker from outside, mid-job; memory() asks each worker for the size of
// its wasm memory.
import { budgets } from "./budgets.js";
import { BudgetExceeded, Cancelled, Fault, fromWire } from "./errors.js";

const DEPTH = 2;

export class WorkerPool {
  #size;
  #module;
  #url;
  #slots = [];
  #queue = [];
  #nextTask = 1;
  #nextSlot = 1;
  #setup = null;
  #setupKey = 0;
  #startFailures = 0;
  #fault = null;
  #nextReq = 1;
  /** Pending memory() answers by request id. */
  #memoryReqs = new Map();
  /** Counters for tests and the status line. */
  stats = { dispatched: 0, completed: 0, respawned: 0, retried: 0, timed_out: 0, compute_ms: 0 };
  /** Called with the live worker count whenever it changes. */
  onWorkers = null;

  /**
   * @param {{size: number, module?: WebAssembly.Module, url?: URL}} opts `module` is the
   *   compiled core, shared with the workers so each skips the download and compile.
   */
  constructor({ size, module, url = new URL("./worker.js", import.meta.url) }) {
    this.#size = size;
    this.#module = module;
    this.#url = url;
  }

  get size() {
    return this.#size;
  }

  get workerCount() {
    return this.#slots.length;
  }

  /** Starts workers up to the pool size (after a terminate, this is the lazy re-spawn). */
  ensure() {
    while (this.#slots.length < this.#size) this.#spawn();
  }

  /** The setup later jobs run under; each worker receives it once, with its first such job. */
  setSetup(setup) {
    this.#setup = setup;
    this.#setupKey += 1;
  }

  /**
   * Runs a study job; resolves to {output, ms} (ms: the worker's compute time).
   * `step` (words) and `budgetMs` name and bound it for the timeout path.
   */
  run(job, { step, budgetMs }) {
    return this.#enqueue({ kind: "job", job, setup: this.#setup, setupKey: this.#setupKey, step, budgetMs }, false);
  }

  /** Runs `simulate` of the core in a worker, ahead of queued study jobs. */
  simulate(setup, allocation, method, { step, budgetMs }) {
    return this.#enqueue({ kind: "simulate", setup, allocation, method, step, budgetMs }, true);
  }

  /** Runs a ride-panel computation of the core (`ride_task`) in a worker, ahead of study jobs. */
  ride(op, setup, args, { step, budgetMs }) {
    return this.#enqueue({ kind: "ride", op, setup, args, step, budgetMs }, true);
  }

  /**
   * Rates a trade-off front's batch of positions (front.js); resolves to {output: ratings,
   * ms}. `setup` is the front's set-up, `key` names it: a worker receives it with its first
   * batch of that key (a fresh worker after a crash receives it again).
   */
  front(positions, setup, key, { step, budgetMs }) {
    return this.#enqueue({ kind: "front", positions, setup, key, step, budgetMs }, false);
  }

  /**
   * Test hook: the next task sent to a worker crashes it ("die"), fails with a fault
   * ("throw") or never returns ("stall"), and so do its next `times − 1` retries (times = 2
   * exhausts the retry; a stall is not retried, it times out).
   */
  injectFault(mode, times = 1) {
    this.#fault = { mode, left: times, task: null };
  }

  /**
   * Test hook: terminates the busiest worker now, in the middle of its job, and handles it
   * as a crashed worker (a terminated worker sends no event of its own). Returns the number
   * of tasks it held, or null when no worker was busy.
   */
  killWorker() {
    let victim = null;
    for (const s of this.#slots) if (s.busy.length && (!victim || s.busy.length > victim.busy.length)) victim = s;
    if (!victim) return null;
    const tasks = victim.busy.length;
    victim.worker.terminate();
    this.#fail(victim, null, "the worker was terminated mid-job");
    return tasks;
  }

  /**
   * Each started worker's wasm memory size in bytes, in slot order. The answer comes after
   * the tasks a worker already holds (it handles messages in order), so ask when idle.
   */
  memory() {
    const asks = this.#slots
      .filter((s) => s.ready)
      .map(
        (slot) =>
          new Promise((resolve) => {
            const req = this.#nextReq++;
            this.#memoryReqs.set(req, { resolve, slot });
            slot.worker.postMessage({ type: "memory", req });
          }),
      );
    return Promise.all(asks);
  }

  /** Stops every worker now; queued and running tasks reject with Cancelled. */
  terminate() {
    const slots = this.#slots;
    this.#slots = [];
    const cancelled = new Cancelled();
    for (const slot of slots) {
      this.#disarm(slot);
      slot.worker.terminate();
      this.#forgetMemoryReqs(slot);
      for (const t of slot.busy) t.reject(cancelled);
    }
    for (const t of this.#queue.splice(0)) t.reject(cancelled);
    this.#startFailures = 0;
    this.#fault = null;
    if (slots.length) this.#notify();
  }

  /** A worker that is gone answers its memory() asks with null. */
  #forgetMemoryReqs(slot) {
    for (const [req, ask] of this.#memoryReqs) {
      if (ask.slot === slot) {
        ask.resolve(null);
        this.#memoryReqs.delete(req);
      }
    }
  }

  #enqueue(task, urgent) {
    return new Promise((resolve, reject) => {
      Object.assign(task, { id: this.#nextTask++, resolve, reject, attempts: 0 });
      if (urgent) this.#queue.unshift(task);
      else this.#queue.push(task);
      this.ensure();
      this.#drain();
    });
  }

  #spawn() {
    const worker = new Worker(this.#url, { type: "module" });
    const slot = { id: this.#nextSlot++, worker, ready: false, busy: [], setupKey: null, frontKey: null, timer: null, timed: null };
    worker.onmessage = (ev) => this.#onMessage(slot, ev.data);
    worker.onerror = (ev) => {
      // Handled here: the pool replaces the worker, so the page need not see an uncaught error.
      ev.preventDefault();
      this.#fail(slot, null, ev.message || "the worker stopped with an error");
    };
    worker.onmessageerror = () => this.#fail(slot, null, "a message from the worker could not be read");
    worker.postMessage({ type: "init", module: this.#module });
    slot.timer = setTimeout(() => this.#fail(slot, null, `the worker did not load the core within ${budgets.startWorkerMs / 1000} s`), budgets.startWorkerMs);
    this.#slots.push(slot);
    this.#notify();
    return slot;
  }

  #notify() {
    this.onWorkers?.(this.#slots.length);
  }

  #drain() {
    while (this.#queue.length) {
      let best = null;
      for (const s of this.#slots) {
        if (s.ready && s.busy.length < DEPTH && (!best || s.busy.length < best.busy.length)) best = s;
      }
      if (!best) return;
      this.#send(best, this.#queue.shift());
    }
  }

  #send(slot, task) {
    let msg;
    if (task.kind === "job") {
      msg = { type: "job", task: task.id, job: task.job };
      if (slot.setupKey !== task.setupKey) {
        msg.setup = task.setup;
        slot.setupKey = task.setupKey;
      }
    } else if (task.kind === "front") {
      msg = { type: "front", task: task.id, positions: task.positions };
      if (slot.frontKey !== task.key) {
        msg.setup = task.setup;
        slot.frontKey = task.key;
      }
    } else if (task.kind === "ride") {
      msg = { type: "ride", task: task.id, op: task.op, setup: task.setup, args: task.args };
    } else {
      msg = { type: "simulate", task: task.id, setup: task.setup, allocation: task.allocation, method: task.method };
    }
    const f = this.#fault;
    if (f && (f.task === null || f.task === task.id)) {
      msg.fault = f.mode;
      f.task = task.id;
      f.left -= 1;
      if (f.left <= 0) this.#fault = null;
    }
    slot.busy.push(task);
    this.stats.dispatched += 1;
    slot.worker.postMessage(msg);
    this.#arm(slot);
  }

  /** Times the task at the head of the slot's queue (the one its worker is running). */
  #arm(slot) {
    const head = slot.busy[0] ?? null;
    if (head === slot.timed) return;
    this.#disarm(slot);
    if (!head) return;
    slot.timed = head;
    slot.timer = setTimeout(() => this.#timeout(slot, head), head.budgetMs);
  }

  #disarm(slot) {
    clearTimeout(slot.timer);
    slot.timer = null;
    slot.timed = null;
  }

  /** The head task ran past its budget: stop its worker, fail the task, keep the rest. */
  #timeout(slot, task) {
    const at = this.#slots.indexOf(slot);
    if (at < 0 || slot.busy[0] !== task) return;
    this.#slots.splice(at, 1);
    this.#disarm(slot);
    slot.worker.terminate();
    this.#forgetMemoryReqs(slot);
    this.stats.respawned += 1;
    this.stats.timed_out += 1;
    if (this.#fault?.task === task.id) this.#fault = null;
    const [, ...rest] = slot.busy;
    for (let i = rest.length - 1; i >= 0; i--) this.#queue.unshift(rest[i]);
    task.reject(new BudgetExceeded(task.step, task.budgetMs));
    this.#spawn();
    this.#drain();
  }

  #onMessage(slot, data) {
    if (!this.#slots.includes(slot)) return;
    if (data.type === "ready") {
      this.#disarm(slot);
      slot.ready = true;
      this.#startFailures = 0;
      this.#drain();
      return;
    }
    if (data.type === "memory") {
      this.#memoryReqs.get(data.req)?.resolve(data.bytes);
      this.#memoryReqs.delete(data.req);
      return;
    }
    if (data.type === "fatal") {
      this.#fail(slot, null, `the worker could not start the core: ${data.message}`);
      return;
    }
    const k = slot.busy.findIndex((t) => t.id === data.task);
    if (k < 0) return;
    const task = slot.busy[k];
    const error = data.type === "failed" ? fromWire(data.error) : null;
    if (error instanceof Fault) {
      this.#fail(slot, task, error.message);
      return;
    }
    slot.busy.splice(k, 1);
    this.#arm(slot);
    if (data.type === "done") {
      this.stats.completed += 1;
      this.stats.compute_ms += data.ms;
      task.resolve({ output: data.output, ms: data.ms });
    } else {
      task.reject(error);
    }
    this.#drain();
  }

  /** Replaces a broken worker; `culprit` (default: the task it was running) is retried once. */
  #fail(slot, culprit, reason) {
    const at = this.#slots.indexOf(slot);
    if (at < 0) return;
    this.#slots.splice(at, 1);
    this.#disarm(slot);
    slot.worker.terminate();
    this.#forgetMemoryReqs(slot);
    this.stats.respawned += 1;
    const tasks = slot.busy;
    culprit ??= tasks[0] ?? null;
    if (!slot.ready) this.#startFailures += 1;
    // Back to the front of the queue, in their original order.
    for (let i = tasks.length - 1; i >= 0; i--) {
      const t = tasks[i];
      if (t === culprit) {
        t.attempts += 1;
        if (t.attempts > 1) {
          t.reject(new Fault(`${t.step} failed twice, on two fresh workers (${reason})`));
          continue;
        }
        this.stats.retried += 1;
      }
      this.#queue.unshift(t);
    }
    if (this.#startFailures >= 2) {
      const err = new Fault(`the compute workers could not start (${reason})`);
      for (const t of this.#queue.splice(0)) t.reject(err);
      this.#notify();
      return;
    }
    this.#spawn();
    this.#drain();
  }
}

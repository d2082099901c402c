// One run of a core driver (the study's or the trade-off front's): the driver lives in its
// own worker (driver.js), the work it hands out runs on the pool (pool.js), and this thread
// only carries messages between them: each finished item goes to the driver, which answers
// with the items that can start now. The driver only moves a swarm once its whole generation
// is back and its report is the same bits whatever order items finish in, so nothing here
// orders work.
//
// Every step has a time budget (budgets.js). A step past its budget ends the run as "failed"
// with the step named; so does any other error. The set-up and the last report received stay.
// study-run.js and front.js say what differs: the driver's message names, the work items and
// how the pool runs one, and when the report has grown.
import { budgets } from "./budgets.js";
import { BudgetExceeded, Cancelled, fromCore } from "./errors.js";

/**
 * Allocations per job for swarms of `particles` on `workers` workers: a generation goes out
 * in about workers / 2 jobs. Every job costs two round trips (pool → this thread → the
 * driver's worker and back), so fewer, larger jobs leave the workers less idle; and every
 * stage has at least two swarms in flight at once (the study's searches and their restarts,
 * the front's anchors and sweeps), so jobs from two swarms still fill every worker. Measured
 * by scripts/bench-web on 2 workers (default study, idle 2-core machine): 9.7 s with four
 * jobs per generation, 8.1 s with two, 6.5 s with one.
 */
export function jobSize(particles, workers) {
  return Math.max(1, Math.ceil((2 * particles) / Math.max(1, workers)));
}

/**
 * `protocol` describes one driver:
 * - `noun`: "study" or "front", in step names ("cancelling the study");
 * - `calls`: the driver worker's message names `{start, cancel, snapshot, complete}`;
 * - `startStep`, `snapshotStep`: what the start and the report steps are called;
 * - `items(reply)`: the work a driver reply hands out;
 * - `reportKey(progress)`: changes whenever the report has grown (a search finished...);
 * - `run(item)`: the pool call for one item, resolving to `{output}`;
 * - `completion(item, output)`: `[args, step]` of the `complete` call that hands it back;
 * - `prepare()` (optional): before the driver starts.
 *
 * `onUpdate()` is called after every completed item (callers throttle) and when the run ends;
 * `onReport()` when a new report arrived (one request at a time). `finished` resolves to
 * {status: "done" | "cancelled" | "failed", error?}.
 */
export class DriverRun {
  #driver;
  #pool;
  #protocol;
  #chunk;
  #inFlight = 0;
  #ended = false;
  #stopping = false;
  #resolve;
  #snapshotting = null;
  #snapshotAgain = false;
  #reportKey = null;
  onUpdate = () => {};
  onReport = () => {};
  startedAt = 0;
  endedAt = 0;
  jobsCompleted = 0;
  status = "running";
  /** The typed error (errors.js) that ended a failed run. */
  error = null;
  /** The driver's last Progress, null before the driver answered. */
  lastProgress = null;
  /** The last report received, null before the first. */
  lastSnapshot = null;

  constructor({ driver, pool, setup, chunk, protocol }) {
    this.setup = setup;
    this.#driver = driver;
    this.#pool = pool;
    this.#chunk = chunk;
    this.#protocol = protocol;
    this.finished = new Promise((r) => (this.#resolve = r));
  }

  async start() {
    this.startedAt = performance.now();
    this.#protocol.prepare?.();
    let reply;
    try {
      reply = await this.#driver.call(this.#protocol.calls.start, { setup: this.setup, chunk: this.#chunk }, { step: this.#protocol.startStep, budgetMs: budgets.startStudyMs });
    } catch (e) {
      this.#end("failed", fromCore(e));
      return this.finished;
    }
    if (this.#stopping) return this.finished;
    this.#take(reply);
    return this.finished;
  }

  /** Stops now: the workers are terminated, the driver hands out no more work, finished parts stay. */
  cancel() {
    if (this.#ended || this.#stopping) return;
    this.#stopping = true;
    this.#pool.terminate();
    // Cancel must land at once even when the driver is deep in a step that will not return:
    // past cancelMs the driver is stopped too, and the last report received stays.
    const stop = setTimeout(() => {
      this.#driver.terminate();
      this.#end("cancelled");
    }, budgets.cancelMs);
    this.#driver
      .call(this.#protocol.calls.cancel, {}, { step: `cancelling the ${this.#protocol.noun}`, budgetMs: budgets.completeJobMs })
      .then((r) => (this.lastProgress = r.progress))
      .then(() => this.#finalReport())
      .catch(() => {})
      .finally(() => {
        clearTimeout(stop);
        this.#end("cancelled");
      });
  }

  /** Asks the driver for a fresh report (one at a time; a request meanwhile runs after it). */
  refreshReport() {
    if (this.#snapshotting) {
      this.#snapshotAgain = true;
      return this.#snapshotting;
    }
    this.#snapshotting = this.#driver
      .call(this.#protocol.calls.snapshot, {}, { step: this.#protocol.snapshotStep, budgetMs: budgets.reportMs })
      .then((snap) => {
        this.lastSnapshot = snap;
        this.onReport();
      })
      .catch((e) => this.#failWith(e))
      .finally(() => {
        this.#snapshotting = null;
        if (this.#snapshotAgain && !this.#ended) {
          this.#snapshotAgain = false;
          this.refreshReport();
        }
      });
    return this.#snapshotting;
  }

  async #finalReport() {
    while (this.#snapshotting) await this.#snapshotting;
    this.#snapshotAgain = false;
    await this.refreshReport();
  }

  #take(reply) {
    const { progress, finished } = reply;
    this.lastProgress = progress;
    // Fetch the report whenever it has grown, so whatever finished is on this side even if
    // the driver is lost later.
    const key = this.#protocol.reportKey(progress);
    if (key !== this.#reportKey && !finished) {
      this.#reportKey = key;
      this.refreshReport();
    }
    if (finished) {
      this.#stopping = true;
      this.#finalReport().finally(() => this.#end(this.error ? "failed" : "done"));
      return;
    }
    const items = this.#protocol.items(reply);
    for (const item of items) this.#dispatch(item);
    if (items.length === 0 && this.#inFlight === 0) {
      // The driver neither finished nor offered work: nothing would ever complete.
      this.#failWith(new Error(`the ${this.#protocol.noun} stalled with no work to do`));
    }
  }

  #dispatch(item) {
    this.#inFlight += 1;
    this.#protocol
      .run(item)
      .then(
        ({ output }) => {
          if (this.#stopping) return;
          const [args, step] = this.#protocol.completion(item, output);
          return this.#driver.call(this.#protocol.calls.complete, args, { step, budgetMs: budgets.completeJobMs }).then((reply) => {
            this.#inFlight -= 1;
            if (this.#stopping) return;
            this.jobsCompleted += 1;
            this.#take(reply);
            this.onUpdate();
          });
        },
        (e) => {
          this.#inFlight -= 1;
          if (e instanceof Cancelled) return;
          throw e;
        },
      )
      .catch((e) => this.#failWith(e));
  }

  #failWith(e) {
    if (this.#ended) return;
    // A call that failed because another step timed out reports that step.
    const err = e?.cause instanceof BudgetExceeded ? e.cause : fromCore(e);
    if (this.error) return;
    this.error = err;
    if (this.#stopping && this.#driver.alive) return;
    this.#stopping = true;
    this.#pool.terminate();
    if (!this.#driver.alive) {
      // The driver itself ran out of time (or crashed): it is gone with its state, and the
      // last report received stays.
      this.#end("failed");
      return;
    }
    // Keep what finished: the driver stops handing out work and reports what it has.
    this.#driver
      .call(this.#protocol.calls.cancel, {}, { step: `stopping the ${this.#protocol.noun}`, budgetMs: budgets.completeJobMs })
      .then(() => this.#finalReport())
      .catch(() => {})
      .finally(() => this.#end("failed"));
  }

  #end(status, error = null) {
    if (this.#ended) return;
    if (error && !this.error) this.error = error;
    this.#ended = true;
    this.#stopping = true;
    this.status = status;
    this.endedAt = performance.now();
    this.onUpdate();
    this.#resolve({ status, error: this.error });
  }
}

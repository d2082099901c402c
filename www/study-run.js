// One study run: the core's study driver lives in its own worker (driver.js), the jobs it
// hands out run on the pool (pool.js), and this thread only carries messages between them:
// each finished job goes to the driver, which answers with the jobs that can start now. The
// driver only moves a swarm once its whole generation is back and the report is the same bits
// whatever order jobs finish in, so nothing here orders work.
//
// Every step has a time budget (budgets.js). A step past its budget ends the run as "failed"
// with the step named; so does any other error. The set-up and the last report received stay.
import { budgets, jobBudgetMs, jobStep } from "./budgets.js";
import { BudgetExceeded, Cancelled, fromCore } from "./errors.js";

/**
 * `onUpdate()` is called after every completed job (callers throttle) and when the run ends;
 * `onReport()` when a new report arrived (the run asks the driver for one whenever a search
 * finishes, a stage changes or a finish job lands, one request at a time). `finished` resolves to {status: "done" |
 * "cancelled" | "failed", error?}.
 */
export class StudyRun {
  #driver;
  #pool;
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
  /** The last report received ({report, json}), null before the first. */
  lastSnapshot = null;

  constructor({ driver, setup, pool }) {
    this.setup = setup;
    this.#driver = driver;
    this.#pool = pool;
    // About two chunks per worker and generation: enough to keep every worker busy, few
    // enough that per-job overhead stays small.
    // The driver divides a duty-cycle job's allocations by the number of conditions (each
    // costs one evaluation per condition); asking for that many times more keeps the jobs per
    // generation at about two per worker, as here each job also costs a round trip through
    // this thread and the driver's worker.
    const conditions = setup.duty?.conditions.length ?? 1;
    this.#chunk = Math.max(1, Math.ceil(setup.pso.particles / (2 * pool.size))) * conditions;
    this.finished = new Promise((r) => (this.#resolve = r));
  }

  async start() {
    this.startedAt = performance.now();
    this.#pool.setSetup(this.setup);
    let reply;
    try {
      reply = await this.#driver.call("start", { setup: this.setup, chunk: this.#chunk }, { step: "starting the study (validation and the baseline evaluation)", budgetMs: budgets.startStudyMs });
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
      .call("cancel", {}, { step: "cancelling the study", budgetMs: budgets.completeJobMs })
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
      .call("snapshot", {}, { step: "building the report", budgetMs: budgets.reportMs })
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

  #take({ jobs, progress, finished }) {
    this.lastProgress = progress;
    // The report grows when a search finishes, a stage changes or a finish job lands: fetch
    // it then, so whatever finished is on this side even if the driver is lost later.
    const key = `${progress.phase}|${progress.runs.map((r) => r.state).join(",")}|${progress.finish_done}`;
    if (key !== this.#reportKey && !finished) {
      this.#reportKey = key;
      this.refreshReport();
    }
    if (finished) {
      this.#stopping = true;
      this.#finalReport().finally(() => this.#end(this.error ? "failed" : "done"));
      return;
    }
    for (const job of jobs) this.#dispatch(job);
    if (jobs.length === 0 && this.#inFlight === 0) {
      // The driver neither finished nor offered work: nothing would ever complete.
      this.#failWith(new Error("the study stalled with no work to do"));
    }
  }

  #dispatch(job) {
    this.#inFlight += 1;
    this.#pool.run(job, { step: jobStep(job), budgetMs: jobBudgetMs(job) }).then(
      ({ output }) => {
        if (this.#stopping) return;
        return this.#driver.call("complete", { id: job.id, output }, { step: `handing the ${job.label} result to the study driver`, budgetMs: budgets.completeJobMs }).then((reply) => {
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
    ).catch((e) => this.#failWith(e));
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
      .call("cancel", {}, { step: "stopping the study", budgetMs: budgets.completeJobMs })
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

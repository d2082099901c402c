// Pumps the core's study driver (a wasm `Study` on this thread) through the worker pool:
// take every job the driver offers, send each to the pool, hand results back with
// complete(), ask again. The driver only moves a swarm once its whole generation is back and
// the report is the same bits whatever order jobs finish in, so nothing here orders work.
import { CancelledError } from "./pool.js";

/**
 * One study run. `onUpdate()` is called after every completed job (callers throttle);
 * `onFinishJob(job)` after each finish-stage job (response simulation, sweep point).
 * `finished` resolves to {status: "done" | "cancelled" | "failed", error?}.
 */
export class StudyRun {
  #study;
  #pool;
  #chunk;
  #inFlight = 0;
  #ended = false;
  #resolve;
  onUpdate = () => {};
  onFinishJob = () => {};
  startedAt = 0;
  endedAt = 0;
  jobsCompleted = 0;
  status = "running";
  error = null;

  constructor({ Study, setup, pool }) {
    this.setup = setup;
    this.#study = new Study(setup);
    this.#pool = pool;
    // About two chunks per worker and generation: enough to keep every worker busy, few
    // enough that per-job overhead stays small.
    this.#chunk = Math.max(1, Math.ceil(setup.pso.particles / (2 * pool.size)));
    this.finished = new Promise((r) => (this.#resolve = r));
  }

  get study() {
    return this.#study;
  }

  start() {
    this.startedAt = performance.now();
    this.#pool.setSetup(this.setup);
    this.#pump();
    return this.finished;
  }

  /** Stops now: the driver hands out no more work, the workers are terminated, finished parts stay. */
  cancel() {
    if (this.#ended) return;
    this.#study.cancel();
    this.#pool.terminate();
    this.#end("cancelled");
  }

  progress() {
    return this.#study.progress();
  }

  report() {
    return this.#study.report();
  }

  reportJson() {
    return this.#study.report_json();
  }

  #pump() {
    if (this.#ended) return;
    if (this.#study.is_finished()) {
      this.#end("done");
      return;
    }
    let jobs;
    try {
      jobs = this.#study.next_jobs(this.#chunk);
    } catch (e) {
      this.#failWith(e);
      return;
    }
    for (const job of jobs) this.#dispatch(job);
    if (jobs.length === 0 && this.#inFlight === 0) {
      // The driver neither finished nor offered work: nothing would ever complete.
      this.#failWith({ field: "study", message: "the study stalled with no work to do" });
    }
  }

  #dispatch(job) {
    this.#inFlight += 1;
    const finishJob = job.task.kind === "responses" || job.label.startsWith("sweep");
    this.#pool.run(job).then(
      ({ output }) => {
        this.#inFlight -= 1;
        if (this.#ended) return;
        try {
          this.#study.complete(job.id, output);
        } catch (e) {
          this.#failWith(e);
          return;
        }
        this.jobsCompleted += 1;
        if (finishJob) this.onFinishJob(job);
        this.#pump();
        this.onUpdate();
      },
      (e) => {
        this.#inFlight -= 1;
        if (this.#ended || e instanceof CancelledError) return;
        this.#failWith(e);
      },
    );
  }

  #failWith(e) {
    if (this.#ended) return;
    this.error = { field: e?.field ?? "study", message: String(e?.message ?? e) };
    // Keep what finished: the driver's report stays readable after cancel.
    this.#study.cancel();
    this.#pool.terminate();
    this.#end("failed");
  }

  #end(status) {
    if (this.#ended) return;
    this.#ended = true;
    this.status = status;
    this.endedAt = performance.now();
    this.onUpdate();
    this.#resolve({ status, error: this.error });
  }
}

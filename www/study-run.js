// One study run: the core's study driver in its worker hands out jobs, the pool runs them
// (driver-run.js carries the messages, keeps the budgets and the last report).
import { jobBudgetMs, jobStep } from "./budgets.js";
import { DriverRun, jobSize } from "./driver-run.js";

/** See DriverRun for the callbacks, `finished` and the fields a caller reads. */
export class StudyRun extends DriverRun {
  constructor({ driver, setup, pool }) {
    // The driver divides a duty-cycle job's allocations by the number of conditions (each
    // costs one evaluation per condition); asking for that many times more keeps the jobs per
    // generation as many as without a duty cycle, since each job also costs a round trip
    // through this thread and the driver's worker.
    const conditions = setup.duty?.conditions.length ?? 1;
    const chunk = jobSize(setup.pso.particles, pool.size) * conditions;
    super({
      driver,
      pool,
      setup,
      chunk,
      protocol: {
        noun: "study",
        calls: { start: "start", cancel: "cancel", snapshot: "snapshot", complete: "complete" },
        startStep: "starting the study (validation and the baseline evaluation)",
        snapshotStep: "building the report",
        prepare: () => pool.setSetup(setup),
        items: (reply) => reply.jobs,
        // The report grows when a search finishes, a stage changes or a finish job lands.
        reportKey: (progress) => `${progress.phase}|${progress.runs.map((r) => r.state).join(",")}|${progress.finish_done}`,
        run: (job) => pool.run(job, { step: jobStep(job), budgetMs: jobBudgetMs(job) }),
        completion: (job, output) => [{ id: job.id, output }, `handing the ${job.label} result to the study driver`],
      },
    });
  }
}

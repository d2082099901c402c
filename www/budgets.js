// Time budgets of the page's worker tasks (milliseconds). A task that runs past its budget
// has its worker terminated and the step named to the user; the set-up and whatever finished
// stay. They are generous, several times what the slowest valid set-up measured on a loaded
// 2-core machine, because a budget that fires on honest work loses that work: they exist to
// end a computation that would never return, not to police slow ones.
//
// The object is live: tests (and scripts) may lower a budget to reach the timeout path fast.
export const budgets = {
  /** Loading the wasm core into a fresh worker. */
  startWorkerMs: 60_000,
  /** Creating the study driver: validation and one baseline evaluation. */
  startStudyMs: 60_000,
  /** Handing one job's output to the driver (a swarm update). */
  completeJobMs: 20_000,
  /** Building the report: the modes of up to three allocations, and its JSON. */
  reportMs: 60_000,
  /** A search job: this much, plus perAllocationMs for each allocation it evaluates. */
  jobMs: 60_000,
  perAllocationMs: 3_000,
  /** A response-history job or a time-domain quick check: one full time-domain simulation. */
  simulationMs: 300_000,
  /** A steady-state quick check: one evaluation, plus the modes. */
  steadyCheckMs: 60_000,
  /** Cancel: the driver's last report after a cancel, before the driver is stopped as well. */
  cancelMs: 30_000,
};

/** The budget of a study job (search evaluations or a response simulation), in ms. */
export function jobBudgetMs(job) {
  if (job.kind === "responses") return budgets.simulationMs;
  // A duty-cycle job rates each allocation once per condition.
  return budgets.jobMs + budgets.perAllocationMs * job.allocation_count * job.condition_count;
}

/** What a study job does, in words, for a timeout message. */
export function jobStep(job) {
  if (job.kind === "responses") return `the response simulation (${job.label})`;
  if (job.label.startsWith("sweep")) return `the sweep point ${job.label}`;
  const n = job.allocation_count;
  if (job.kind === "travel_polish") return `polishing the ${job.label} search (at most ${n} evaluations)`;
  // The finish stage's "duty cycle conditions" job: the final designs in every condition.
  if (job.label.startsWith("duty")) return `rating ${n} designs in every condition of the duty cycle`;
  return `evaluating ${n} allocation${n === 1 ? "" : "s"} for the ${job.label} search`;
}

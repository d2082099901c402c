// The page's wasm bundle in node, and a study run through its Study and Runner exports one job
// at a time, as the page's driver worker and compute workers run them: for
// tests/page/bundle.test.mjs and scripts/count-jobs.mjs.
import { readFileSync } from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

/** Loads and instantiates the bundle in the package directory `pkg` (www/pkg). */
export async function loadBundle(pkg) {
  const core = await import(pathToFileURL(path.join(pkg, "trackride.js")).href);
  await core.default({ module_or_path: readFileSync(path.join(pkg, "trackride_bg.wasm")) });
  return core;
}

/**
 * Runs the study of `setup` until it finishes or `limit` jobs have run. Returns the study, the
 * jobs run and the evaluations their particle jobs asked for.
 */
export function runStudyJobs(core, setup, limit = Infinity) {
  const study = new core.Study(setup);
  const runner = new core.Runner();
  runner.set_setup(setup);
  let jobs = 0;
  let evaluations = 0;
  while (jobs < limit && !study.is_finished()) {
    const batch = study.next_jobs(40);
    if (batch.length === 0) throw new Error("the driver handed out no job before it finished");
    for (const job of batch.slice(0, limit - jobs)) {
      study.complete(job.id, runner.run(job));
      jobs++;
      if (job.kind === "indexes") evaluations += job.allocation_count;
    }
  }
  return { study, jobs, evaluations };
}

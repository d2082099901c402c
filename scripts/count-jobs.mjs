// Runs the first N jobs of the default study in node on the page's wasm build (argv: the
// package directory, N), the way the page's pool runs them but in one thread: for
// scripts/count-instructions, which counts this run's instructions.
import fs from "node:fs";
import path from "node:path";

const [pkg, limitArg] = process.argv.slice(2);
const limit = Number(limitArg);
const m = await import(path.resolve(pkg, "trackride.js"));
await m.default({ module_or_path: fs.readFileSync(path.join(pkg, "trackride_bg.wasm")) });
const setup = m.default_setup();
const study = new m.Study(setup);
const runner = new m.Runner();
runner.set_setup(setup);
let done = 0;
let evaluations = 0;
while (done < limit && !study.is_finished()) {
  const jobs = study.next_jobs(40);
  if (jobs.length === 0) break;
  for (const job of jobs) {
    if (done === limit) break;
    study.complete(job.id, runner.run(job));
    done++;
    if (job.kind === "indexes") evaluations += job.allocation_count;
  }
}
console.log(`${done} jobs, ${evaluations} evaluations`);

// Runs the first N jobs of the default study in node on the page's wasm build (argv: the
// package directory, N), in one thread: for scripts/count-instructions, which counts this
// run's instructions.
import path from "node:path";
import { loadBundle, runStudyJobs } from "./node-study.mjs";

const [pkg, limit] = process.argv.slice(2);
const core = await loadBundle(path.resolve(pkg));
const { jobs, evaluations } = runStudyJobs(core, core.default_setup(), Number(limit));
console.log(`${jobs} jobs, ${evaluations} evaluations`);

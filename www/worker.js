// A compute worker: one wasm instance and one Runner, kept alive between jobs so the road
// plan is built once per study. Protocol (all messages are plain objects):
//   in:  {type: "init", module?}                     -> out {type: "ready"} | {type: "fatal", message}
//   in:  {type: "job", task, job, setup?}            -> out {type: "done", task, output, ms}
//   in:  {type: "simulate", task, setup, allocation, method} -> out {type: "done", task, output, ms}
//   in:  {type: "memory", req}                       -> out {type: "memory", req, bytes}
//   any task may carry `fault: "die" | "throw"` (test hook): crash the worker or fail the task
//   failures: {type: "failed", task, error: {field, message}, internal}
// `setup` rides along with a job only when the pool knows this worker has not seen it yet.
import init, { Runner, simulate } from "./pkg/trackride.js";

let runner = null;
let ready = null;
/** The instance's linear memory: its size is what a long session must not keep growing. */
let memory = null;

// Errors from the core are {field, message}; anything else (a wasm trap, a bug) is internal
// and worth a retry on a fresh worker.
function describe(e) {
  if (e && typeof e === "object" && typeof e.field === "string" && typeof e.message === "string") {
    return { error: { field: e.field, message: e.message }, internal: e.field === "internal" };
  }
  return { error: { field: "internal", message: String(e?.message ?? e) }, internal: true };
}

function handle(msg) {
  if (msg.fault) {
    // "die" escapes every handler, as a crashed worker would; "throw" is a task that fails.
    if (msg.fault === "die") setTimeout(() => { throw new Error("injected worker crash"); });
    else postMessage({ type: "failed", task: msg.task, ...describe(new Error("injected job failure")) });
    return;
  }
  const t0 = performance.now();
  try {
    let output;
    if (msg.type === "job") {
      if (msg.setup) {
        runner ??= new Runner();
        runner.set_setup(msg.setup);
      }
      output = runner.run(msg.job);
    } else {
      output = simulate(msg.setup, msg.allocation ?? null, msg.method);
    }
    postMessage({ type: "done", task: msg.task, output, ms: performance.now() - t0 });
  } catch (e) {
    postMessage({ type: "failed", task: msg.task, ...describe(e) });
  }
}

self.onmessage = (ev) => {
  const msg = ev.data;
  if (msg.type === "init") {
    ready = init(msg.module ? { module_or_path: msg.module } : undefined).then(
      (wasm) => {
        memory = wasm.memory;
        postMessage({ type: "ready" });
      },
      (e) => postMessage({ type: "fatal", message: String(e?.message ?? e) }),
    );
    return;
  }
  // Messages keep their order: every task waits on the same init promise.
  if (msg.type === "memory") ready.then(() => postMessage({ type: "memory", req: msg.req, bytes: memory?.buffer.byteLength ?? 0 }));
  else ready.then(() => handle(msg));
};

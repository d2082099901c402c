// A compute worker: one wasm instance and one Runner, kept alive between jobs so the road
// plan is built once per study. Protocol (all messages are plain objects):
//   in:  {type: "init", module?}                     -> out {type: "ready"} | {type: "fatal", message}
//   in:  {type: "job", task, job, setup?}            -> out {type: "done", task, output, ms}
//        (`job` as Study.next_jobs gives it: id, label, kind, allocation_count,
//        condition_count and the job itself as JSON text, src/web.rs's PageJob)
//        (a particle job's `output` is a Float64Array, handed over: src/study/wire.rs)
//   in:  {type: "simulate", task, setup, allocation, method} -> out {type: "done", task, output, ms}
//   in:  {type: "ride", task, op, setup, args}        -> out {type: "done", task, output, ms} (ride.js)
//   in:  {type: "front", task, positions, setup?}  -> out {type: "done", task, output, ms} (the
//        ratings of a trade-off front's batch; `setup` rides along with a new front's first batch)
//   in:  {type: "memory", req}                       -> out {type: "memory", req, bytes}
//   in:  {type: "bench", task, min_ms}               -> out {type: "done", task, output, ms}
//        (scripts/bench-web: the steady evaluator's rates in this one worker)
//   failures: {type: "failed", task, error} with `error` tagged as in errors.js:
//   {kind: "input", field, message} (the core refused the input) or {kind: "fault", message}
//   any task may carry `fault: "die" | "throw" | "stall"` (test hook): crash the worker, fail
//   the task with a fault, or never answer (spin until the pool's budget terminates it)
// `setup` rides along with a job only when the pool knows this worker has not seen it yet.
import { toWire } from "./errors.js";
import init, { FrontRater, Runner, bench_steady, ride_task, simulate } from "./pkg/trackride.js";

let runner = null;
let frontRater = null;
let ready = null;
/** The instance's linear memory: its size is what a long session must not keep growing. */
let memory = null;

function handle(msg) {
  if (msg.fault === "die") {
    // Escapes every handler, as a crashed worker would.
    setTimeout(() => {
      throw new Error("injected worker crash");
    });
    return;
  }
  if (msg.fault === "throw") {
    postMessage({ type: "failed", task: msg.task, error: toWire(new Error("injected job failure")) });
    return;
  }
  if (msg.fault === "stall") {
    // A computation that never returns, as a core hang would: only termination ends it.
    for (;;);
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
    } else if (msg.type === "front") {
      if (msg.setup) {
        frontRater?.free();
        frontRater = null;
        frontRater = new FrontRater(msg.setup);
      }
      if (!frontRater) throw new Error("a front batch before the front's set-up");
      output = frontRater.rate(msg.positions);
    } else if (msg.type === "bench") {
      output = bench_steady(msg.min_ms);
    } else if (msg.type === "ride") {
      output = ride_task(msg.op, msg.setup, msg.args);
    } else {
      output = simulate(msg.setup, msg.allocation ?? null, msg.method);
    }
    // A particle job's output is one Float64Array (src/study/wire.rs): handed over, not copied.
    const transfer = output instanceof Float64Array ? [output.buffer] : [];
    postMessage({ type: "done", task: msg.task, output, ms: performance.now() - t0 }, transfer);
  } catch (e) {
    postMessage({ type: "failed", task: msg.task, error: toWire(e) });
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

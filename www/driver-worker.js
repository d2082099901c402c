// The study driver's worker: owns the core's Study (src/web.rs) so that nothing the driver
// does — creating a study (one baseline evaluation), taking job outputs, building the report
// (modes, JSON) — runs on the page's main thread. The compute jobs it hands out run on the
// pool (pool.js); the main thread only carries messages between the two.
// Protocol (plain objects):
//   in:  {type: "init", module?}           -> out {type: "ready"} | {type: "fatal", message}
//   in:  {type: "call", req, op, args}     -> out {type: "reply", req, value} | {type: "reply", req, error}
// (a job is src/web.rs's PageJob, its JSON text beside the fields the page reads; a particle
// job's `output` is a Float64Array, src/study/wire.rs)
// ops: start {setup, chunk} -> {jobs, progress}; complete {id, output} -> {jobs, progress,
//   finished}; cancel -> {progress}; snapshot -> {report, json}; probe {setup, count} -> jobs
//   (the first jobs of a fresh study, for the cost estimate; the study is dropped);
//   memory -> the byte size of this instance's wasm memory.
// The trade-off front's driver (front.js runs it in a driver worker of its own) has the same
// shape: front_start {setup, chunk} -> {batches, progress}; front_complete {id, ratings} ->
//   {batches, progress, finished}; front_cancel -> {progress}; front_snapshot -> {report, csv}.
// `error` is tagged as in errors.js. A call with `stall: true` (test hook) never returns.
import { toWire } from "./errors.js";
import init, { Front, Study } from "./pkg/trackride.js";

let study = null;
let front = null;
let frontChunk = 1;
let chunk = 1;
let ready = null;
/** The instance's linear memory, for the page's memory figures. */
let memory = null;

function nextJobs() {
  return study.is_finished() ? [] : study.next_jobs(chunk);
}

const OPS = {
  start({ setup, chunk: c }) {
    study?.free();
    study = null;
    study = new Study(setup);
    chunk = c;
    return { jobs: nextJobs(), progress: study.progress() };
  },
  complete({ id, output }) {
    study.complete(id, output);
    return { jobs: nextJobs(), progress: study.progress(), finished: study.is_finished() };
  },
  cancel() {
    study.cancel();
    return { progress: study.progress() };
  },
  snapshot() {
    return study.snapshot();
  },
  memory() {
    return memory?.buffer.byteLength ?? 0;
  },
  front_start({ setup, chunk: c }) {
    front?.free();
    front = null;
    front = new Front(setup);
    frontChunk = c;
    return { batches: front.next_batches(frontChunk), progress: front.progress() };
  },
  front_complete({ id, ratings }) {
    front.complete(id, ratings);
    const finished = front.is_finished();
    return { batches: finished ? [] : front.next_batches(frontChunk), progress: front.progress(), finished };
  },
  front_cancel() {
    front.cancel();
    return { progress: front.progress() };
  },
  front_snapshot() {
    return front.snapshot();
  },
  probe({ setup, count }) {
    const s = new Study(setup);
    try {
      return s.next_jobs(count);
    } finally {
      s.free();
    }
  },
};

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
  ready.then(() => {
    if (msg.stall) for (;;);
    try {
      const op = OPS[msg.op];
      if (!op) throw new Error(`unknown driver call ${msg.op}`);
      if (msg.op.startsWith("front_")) {
        if (msg.op !== "front_start" && !front) throw new Error(`driver call ${msg.op} before front_start`);
      } else if (!["start", "probe", "memory"].includes(msg.op) && !study) throw new Error(`driver call ${msg.op} before start`);
      postMessage({ type: "reply", req: msg.req, value: op(msg.args ?? {}) });
    } catch (e) {
      postMessage({ type: "reply", req: msg.req, error: toWire(e) });
    }
  });
};

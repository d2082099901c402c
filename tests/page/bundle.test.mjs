// The page's wasm bundle, as scripts/build-web ships it (wasm-bindgen's output after
// binaryen's wasm-opt), runs the default study to the very report the native CLI writes:
// every number the same, bit for bit. The study runs in this Node process, through the same
// Study and Runner exports the page's driver worker and compute workers use, one job at a time.
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import os from "node:os";
import path from "node:path";
import { test } from "node:test";
import { loadBundle, runStudyJobs } from "../../scripts/node-study.mjs";
import { REPO_ROOT } from "./browser.mjs";

test("the page's wasm bundle gives the native study's report, bit for bit", async () => {
  const core = await loadBundle(path.join(REPO_ROOT, "www", "pkg"));
  const { study, jobs } = runStudyJobs(core, core.default_setup());
  const wasm = JSON.parse(study.report_json());

  // The CLI from the same sources (a no-op when scripts/test's native section built it).
  execFileSync("cargo", ["build", "--release", "--quiet"], { cwd: REPO_ROOT, stdio: "inherit" });
  const dir = mkdtempSync(path.join(os.tmpdir(), "trackride-bundle-"));
  try {
    const file = path.join(dir, "native.json");
    execFileSync(path.join(REPO_ROOT, "target", "release", "trackride"), ["study", "--json", file], { cwd: REPO_ROOT });
    const native = JSON.parse(readFileSync(file, "utf8"));
    // Both sides print each f64 as its shortest round-trip decimal, so equal numbers here are
    // equal bits (a difference in the last place would print, and parse, differently).
    assert.deepStrictEqual(wasm, native);
    assert.ok(jobs > 100 && wasm.e0.length === 5, `${jobs} jobs`);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

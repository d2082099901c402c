// Shared harness for the page tests (tests/page/*.test.mjs, run with
// `node --test`). Uses playwright-core with the system Chromium; no browser
// downloads.
//
//   import { openPage } from "./browser.mjs";
//   test("thing", async (t) => {
//     const { page, errors, response } = await openPage(t, "/");
//     ...
//     assertNoErrors(errors);
//   });
//
// Site URL: $TRACKRIDE_URL (scripts/test sets it). If unset, an in-process
// static server is started on a free port serving the repo root, so
// `node --test tests/page/` works on its own after scripts/build-web.

import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

export const REPO_ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");

export const CHROMIUM_PATH = process.env.TRACKRIDE_CHROMIUM || "/usr/bin/chromium";

export const CHROMIUM_ARGS = [
  "--headless",
  "--no-sandbox",
  "--disable-gpu",
  "--disable-dev-shm-usage",
  "--disable-background-networking",
  "--disable-component-update",
  "--disable-sync",
  "--no-first-run",
  "--disable-quic",
];

/** Launch and action timeouts (ms): hang detectors, generous enough for a busy machine. */
const LOADED_MACHINE_TIMEOUT_MS = 120_000;
/** How long closing a browser may take before its processes are killed (ms). */
const CLOSE_TIMEOUT_MS = 60_000;

let serverPromise = null;

/** Base URL of the site, always ending in "/". */
export async function baseUrl() {
  const env = process.env.TRACKRIDE_URL;
  if (env) return env.endsWith("/") ? env : `${env}/`;
  if (!serverPromise) {
    serverPromise = import("../../scripts/static-server.mjs").then(async ({ startServer }) => {
      const srv = await startServer({ root: REPO_ROOT, port: 0 });
      srv.server.unref();
      return srv;
    });
  }
  return (await serverPromise).url;
}

/** Absolute URL for a site-relative path such as "/" or "www/pkg/x.wasm". */
export async function siteUrl(p = "/") {
  return new URL(p.replace(/^\/+/, ""), await baseUrl()).href;
}

/**
 * Launches Chromium with a fresh, temporary user-data-dir (so no service
 * worker, cache or storage leaks between tests). Returns a playwright
 * BrowserContext; closing it also deletes the profile directory.
 * @param {import("playwright-core").BrowserContextOptions} [options]
 */
export async function launch(options = {}) {
  const userDataDir = mkdtempSync(path.join(tmpdir(), "trackride-chromium-"));
  let context;
  try {
    context = await chromium.launchPersistentContext(userDataDir, {
      executablePath: CHROMIUM_PATH,
      args: CHROMIUM_ARGS,
      headless: true,
      viewport: { width: 1280, height: 800 },
      // Starting Chromium on a machine whose cores are all busy can take well over the 30 s
      // default; that is slowness, not a failure.
      timeout: LOADED_MACHINE_TIMEOUT_MS,
      ...options,
    });
    // The same for every action's wait (a click waits for its button to be enabled, say):
    // a hang detector, sized for a fully loaded machine.
    context.setDefaultTimeout(LOADED_MACHINE_TIMEOUT_MS);
  } catch (err) {
    rmSync(userDataDir, { recursive: true, force: true });
    throw err;
  }
  // Delete the profile once Chromium has exited. Best effort: never let
  // cleanup turn a passing test into a failing one.
  const removeProfile = () => {
    try {
      rmSync(userDataDir, { recursive: true, force: true, maxRetries: 10, retryDelay: 100 });
    } catch {
      // left in the temp dir
    }
  };
  const close = context.close.bind(context);
  context.close = async (...args) => {
    try {
      // Closing waits for Chromium to exit, which a stuck renderer can keep from happening;
      // a test's cleanup must not hang the suite, so after the bound the processes of this
      // profile (and only those: the profile path is in their command line) are killed.
      let timer;
      const bound = new Promise((resolve) => (timer = setTimeout(() => resolve("timeout"), CLOSE_TIMEOUT_MS)));
      const how = await Promise.race([close(...args).then(() => "closed"), bound]);
      clearTimeout(timer);
      if (how === "timeout") {
        console.error(`browser.mjs: Chromium did not close within ${CLOSE_TIMEOUT_MS / 1000} s; killing the processes of ${userDataDir}`);
        try {
          execFileSync("pkill", ["-KILL", "-f", userDataDir]);
        } catch {
          // none left
        }
      }
    } finally {
      removeProfile();
    }
  };
  return context;
}

// Chromium fetches /favicon.ico on its own when the page declares no icon;
// that 404 is not the page's doing. Pass { favicon: true } to keep it.
const FAVICON_404 = /^Failed to load resource: .*\/favicon\.ico:/;

/**
 * Records console errors, uncaught page errors and failed requests of a page.
 * Returns a live array of { type, text, location? }.
 * Options:
 *   ignore    array of RegExp, tested against "text location"
 *   warnings  also record console warnings
 *   favicon   also record the browser's own /favicon.ico 404
 */
export function collectErrors(page, { ignore = [], warnings = false, favicon = false } = {}) {
  const errors = [];
  const rules = favicon ? ignore : [...ignore, FAVICON_404];
  const push = (e) => {
    const subject = `${e.text} ${e.location ?? ""}`;
    if (!rules.some((re) => re.test(subject))) errors.push(e);
  };
  page.on("console", (msg) => {
    const type = msg.type();
    if (type === "error" || (warnings && type === "warning")) {
      const loc = msg.location();
      push({
        type: `console.${type}`,
        text: msg.text(),
        location: loc?.url ? `${loc.url}:${loc.lineNumber}:${loc.columnNumber}` : undefined,
      });
    }
  });
  page.on("pageerror", (err) => push({ type: "pageerror", text: err.stack || String(err) }));
  page.on("requestfailed", (req) => {
    const failure = req.failure()?.errorText ?? "failed";
    // Aborted navigations/requests on page close are not errors of the page.
    if (failure !== "net::ERR_ABORTED") {
      push({ type: "requestfailed", text: `${req.method()} ${req.url()}: ${failure}` });
    }
  });
  return errors;
}

/** Fails with a readable list if any errors were collected. */
export function assertNoErrors(errors, message = "page reported errors") {
  assert.equal(
    errors.length,
    0,
    `${message}:\n${errors.map((e) => `  [${e.type}] ${e.text}${e.location ? ` (${e.location})` : ""}`).join("\n")}`,
  );
}

/**
 * One-stop helper: launches a browser, opens `p` (site-relative), and
 * registers cleanup on the node:test context `t`.
 * Returns { context, page, errors, response, url }.
 * @param {import("node:test").TestContext} t
 */
export async function openPage(
  t,
  p = "/",
  { waitUntil = "load", ignore, warnings, favicon, contextOptions } = {},
) {
  const context = await launch(contextOptions);
  t.after(() => context.close());
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = collectErrors(page, { ignore, warnings, favicon });
  const url = await siteUrl(p);
  const response = await page.goto(url, { waitUntil });
  return { context, page, errors, response, url };
}

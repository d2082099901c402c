// Smoke test: the site root loads, the wasm is served as application/wasm,
// and the page logs no errors while it starts up.
import assert from "node:assert/strict";
import { test } from "node:test";
import { assertNoErrors, openPage, siteUrl } from "./browser.mjs";

test("wasm bundle is served with content-type application/wasm", async () => {
  const res = await fetch(await siteUrl("www/pkg/trackride_bg.wasm"));
  assert.equal(res.status, 200, "www/pkg/trackride_bg.wasm: run scripts/build-web first");
  assert.equal(res.headers.get("content-type"), "application/wasm");
  const bytes = new Uint8Array(await res.arrayBuffer());
  assert.deepEqual([...bytes.subarray(0, 4)], [0x00, 0x61, 0x73, 0x6d], "wasm magic number");
});

test("site root loads with HTTP 200 and no console errors", async (t) => {
  const { page, errors, response } = await openPage(t, "/", { waitUntil: "networkidle" });
  assert.ok(response, "navigation produced a response");
  assert.equal(response.status(), 200);
  assert.match(response.headers()["content-type"] ?? "", /^text\/html/);
  // Give module scripts / wasm start-up a moment to report late errors.
  await page.waitForTimeout(500);
  assertNoErrors(errors);
});

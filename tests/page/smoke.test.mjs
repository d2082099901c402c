// Smoke test: the site root loads, the wasm is served as application/wasm,
// and the page logs no errors while it starts up. Also: the site is a plain folder that works
// from any sub-path, and its markup and scripts stay inside the strict CSP a later issue adds
// (script-src 'self' 'wasm-unsafe-eval'; style-src 'self').
import assert from "node:assert/strict";
import { readdirSync, readFileSync } from "node:fs";
import { createServer } from "node:http";
import path from "node:path";
import { test } from "node:test";
import { assertNoErrors, baseUrl, openPage, REPO_ROOT, siteUrl } from "./browser.mjs";
import { pageReady, until } from "./helpers.mjs";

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
  // Errors of the module scripts and the wasm start-up are in once the page says it is up.
  await pageReady(page);
  assertNoErrors(errors);
});

test("markup and scripts need no inline script, inline style or CDN", () => {
  const html = readFileSync(path.join(REPO_ROOT, "index.html"), "utf8");
  assert.doesNotMatch(html, /<script(?![^>]*\bsrc=)[^>]*>/i, "inline <script>");
  assert.doesNotMatch(html, /\son[a-z]+\s*=/i, "inline event handler");
  assert.doesNotMatch(html, /\sstyle\s*=/i, "inline style attribute");
  assert.doesNotMatch(html, /<style[\s>]/i, "inline <style>");
  for (const [, url] of html.matchAll(/\s(?:src|href)="([^"]*)"/g)) {
    assert.doesNotMatch(url, /^(\/|[a-z]+:)/i, `${url}: must be relative to the page`);
  }
  const www = path.join(REPO_ROOT, "www");
  const scripts = [...readdirSync(www).filter((n) => n.endsWith(".js")), ...readdirSync(path.join(www, "setup")).map((n) => `setup/${n}`)];
  for (const f of scripts.filter((n) => n.endsWith(".js"))) {
    const src = readFileSync(path.join(www, f), "utf8");
    assert.doesNotMatch(src, /\.innerHTML\b|insertAdjacentHTML|outerHTML\s*=|document\.write/, `${f}: HTML from strings`);
    assert.doesNotMatch(src, /setAttribute\(\s*["']style["']|\.style\.|cssText/, `${f}: inline style`);
    // h(tag, {style: …}) sets a style attribute too, which the policy blocks (a console error).
    assert.doesNotMatch(src, /[{,]\s*style:\s*["'`]/, `${f}: inline style through h()`);
    assert.doesNotMatch(src, /\beval\(|new Function\(/, `${f}: eval`);
    assert.doesNotMatch(src, /https?:\/\//, `${f}: absolute URL`);
  }
});

test("the site works from a sub-path", async (t) => {
  // A front server that serves the site under /some/deep/path/ only.
  const upstream = await baseUrl();
  const prefix = "/some/deep/path/";
  const front = createServer(async (req, res) => {
    if (!req.url.startsWith(prefix)) {
      res.writeHead(404).end();
      return;
    }
    const r = await fetch(new URL(req.url.slice(prefix.length), upstream));
    res.writeHead(r.status, { "content-type": r.headers.get("content-type") ?? "application/octet-stream" });
    res.end(Buffer.from(await r.arrayBuffer()));
  });
  await new Promise((resolve) => front.listen(0, "127.0.0.1", resolve));
  t.after(() => front.close());
  const url = `http://127.0.0.1:${front.address().port}${prefix}`;
  const { launch, collectErrors } = await import("./browser.mjs");
  const context = await launch();
  t.after(() => context.close());
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = collectErrors(page);
  await page.goto(url);
  await pageReady(page);
  // The workers and their wasm load from the same sub-path: a quick simulate proves it.
  await page.click("#quick-run");
  await until(page, () => /ms in a worker/.test(document.getElementById("quick-status").textContent));
  assertNoErrors(errors);
});

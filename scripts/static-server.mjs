#!/usr/bin/env node
// Tiny dependency-free static file server for the trackride site.
//
//   node scripts/static-server.mjs [--root DIR] [--port PORT] [--port-file FILE] [--log]
//
// Binds 127.0.0.1 only. PORT 0 picks a free port; --port-file writes the port
// that was bound (for scripts that start the server in the background).
// Serves GET/HEAD, `Cache-Control: no-cache` on everything, correct MIME types
// (application/wasm for .wasm), index.html for directories, 404 for anything
// missing, hidden (dot-file) or outside the root (symlinks included).
//
// Also importable: `import { startServer } from "./static-server.mjs"`.

import { createReadStream } from "node:fs";
import { realpath, rename, stat, writeFile } from "node:fs/promises";
import { createServer } from "node:http";
import path from "node:path";
import { fileURLToPath } from "node:url";

export const HOST = "127.0.0.1";

export const MIME_TYPES = {
  ".html": "text/html; charset=utf-8",
  ".htm": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".css": "text/css; charset=utf-8",
  ".json": "application/json; charset=utf-8",
  ".map": "application/json; charset=utf-8",
  ".webmanifest": "application/manifest+json; charset=utf-8",
  ".wasm": "application/wasm",
  ".svg": "image/svg+xml",
  ".png": "image/png",
  ".jpg": "image/jpeg",
  ".jpeg": "image/jpeg",
  ".gif": "image/gif",
  ".webp": "image/webp",
  ".ico": "image/x-icon",
  ".woff": "font/woff",
  ".woff2": "font/woff2",
  ".ttf": "font/ttf",
  ".txt": "text/plain; charset=utf-8",
  ".md": "text/markdown; charset=utf-8",
  ".csv": "text/csv; charset=utf-8",
  ".xml": "application/xml; charset=utf-8",
  ".pdf": "application/pdf",
};

export function mimeType(file) {
  return MIME_TYPES[path.extname(file).toLowerCase()] ?? "application/octet-stream";
}

function isInside(root, p) {
  return p === root || p.startsWith(root.endsWith(path.sep) ? root : root + path.sep);
}

function send(res, status, body, headers = {}) {
  res.writeHead(status, {
    "Content-Type": "text/plain; charset=utf-8",
    "Content-Length": Buffer.byteLength(body),
    "Cache-Control": "no-cache",
    "X-Content-Type-Options": "nosniff",
    ...headers,
  });
  res.end(res.req.method === "HEAD" ? undefined : body);
}

// Resolves a request path to a file under root, or returns null (-> 404) or a
// redirect target string for directories requested without a trailing slash.
async function resolve(root, urlPath) {
  let decoded;
  try {
    decoded = decodeURIComponent(urlPath);
  } catch {
    return { status: 400 };
  }
  if (decoded.includes("\0") || decoded.includes("\\")) return { status: 400 };
  const segments = decoded.split("/").filter((s) => s !== "");
  // No "..", no hidden files or directories (.git, .cargo, ...).
  if (segments.some((s) => s === ".." || s.startsWith("."))) return { status: 404 };

  let file = path.join(root, ...segments);
  if (!isInside(root, file)) return { status: 404 };
  let st;
  try {
    // Follow symlinks, but only to targets that are still inside root.
    file = await realpath(file);
    if (!isInside(root, file)) return { status: 404 };
    st = await stat(file);
    if (st.isDirectory()) {
      if (!urlPath.endsWith("/")) return { status: 301, location: `${urlPath}/` };
      file = await realpath(path.join(file, "index.html"));
      if (!isInside(root, file)) return { status: 404 };
      st = await stat(file);
    }
  } catch {
    return { status: 404 };
  }
  if (!st.isFile()) return { status: 404 };
  return { status: 200, file, size: st.size };
}

/**
 * Starts the server. Resolves to { server, port, url, close() }.
 * @param {{root?: string, port?: number, log?: boolean}} [opts]
 */
export async function startServer({ root = process.cwd(), port = 0, log = false } = {}) {
  const rootReal = await realpath(path.resolve(root));
  const server = createServer(async (req, res) => {
    const started = Date.now();
    res.on("finish", () => {
      if (log) {
        console.log(`${req.method} ${req.url} ${res.statusCode} ${Date.now() - started}ms`);
      }
    });
    try {
      if (req.method !== "GET" && req.method !== "HEAD") {
        send(res, 405, "method not allowed\n", { Allow: "GET, HEAD" });
        return;
      }
      let urlPath;
      try {
        const raw = req.url ?? "/";
        // Origin-form ("/path") is the norm; "//x" must stay a path, not a host.
        urlPath = (raw.startsWith("/") ? new URL(`http://localhost${raw}`) : new URL(raw)).pathname;
      } catch {
        send(res, 400, "bad request\n");
        return;
      }
      const r = await resolve(rootReal, urlPath);
      if (r.status === 301) {
        send(res, 301, `moved to ${r.location}\n`, { Location: r.location });
        return;
      }
      if (r.status !== 200) {
        send(res, r.status, r.status === 400 ? "bad request\n" : "not found\n");
        return;
      }
      res.writeHead(200, {
        "Content-Type": mimeType(r.file),
        "Content-Length": r.size,
        "Cache-Control": "no-cache",
        "X-Content-Type-Options": "nosniff",
      });
      if (req.method === "HEAD") {
        res.end();
        return;
      }
      const stream = createReadStream(r.file);
      stream.on("error", () => res.destroy());
      stream.pipe(res);
    } catch (err) {
      console.error(`static-server: ${req.method} ${req.url}: ${err?.stack ?? err}`);
      if (!res.headersSent) send(res, 500, "internal error\n");
      else res.destroy();
    }
  });

  await new Promise((ok, fail) => {
    server.once("error", fail);
    server.listen(port, HOST, () => {
      server.off("error", fail);
      ok();
    });
  });
  const bound = server.address().port;
  return {
    server,
    port: bound,
    url: `http://${HOST}:${bound}/`,
    close: () =>
      new Promise((ok) => {
        server.close(() => ok());
        server.closeAllConnections?.();
      }),
  };
}

function parseArgs(argv) {
  const opts = { root: process.cwd(), port: 8080, portFile: null, log: false };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const value = () => {
      if (i + 1 >= argv.length) throw new Error(`${a} needs a value`);
      return argv[++i];
    };
    if (a === "--root") opts.root = value();
    else if (a === "--port") opts.port = Number(value());
    else if (a === "--port-file") opts.portFile = value();
    else if (a === "--log") opts.log = true;
    else if (a === "-h" || a === "--help") {
      console.log(
        "usage: static-server.mjs [--root DIR] [--port PORT] [--port-file FILE] [--log]",
      );
      process.exit(0);
    } else throw new Error(`unknown argument: ${a}`);
  }
  if (!Number.isInteger(opts.port) || opts.port < 0 || opts.port > 65535) {
    throw new Error(`invalid port: ${opts.port}`);
  }
  return opts;
}

async function main() {
  let opts;
  try {
    opts = parseArgs(process.argv.slice(2));
  } catch (err) {
    console.error(`static-server: ${err.message}`);
    process.exit(2);
  }
  const srv = await startServer(opts);
  if (opts.portFile) {
    // Write-then-rename so a poller never sees a half-written file.
    await writeFile(`${opts.portFile}.tmp`, `${srv.port}\n`);
    await rename(`${opts.portFile}.tmp`, opts.portFile);
  }
  console.log(`trackride: serving ${path.resolve(opts.root)}`);
  console.log(`trackride: open ${srv.url}`);
  const stop = () => srv.close().then(() => process.exit(0));
  process.on("SIGINT", stop);
  process.on("SIGTERM", stop);
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  main().catch((err) => {
    console.error(`static-server: ${err?.message ?? err}`);
    process.exit(1);
  });
}

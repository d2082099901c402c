// trackride's service worker: the page works offline after one visit.
//
// scripts/build-web generates the site-root sw.js from this template, filling in the build
// hash and the list of every file the page needs (the lines marked "build-web"). The worker
// must sit at the site root: a service worker controls only URLs under its own directory,
// and widening that needs a Service-Worker-Allowed response header, which a plain static
// host cannot send. Being generated per build, sw.js changes whenever any file of the site
// does, which is how the browser learns that there is a new version to install.
//
// - install: precache the build's files into a cache named after the build (bypassing the
//   HTTP cache), and check that the copy is one build (build.json says BUILD); a first
//   install takes over at once, an update waits for the page's go-ahead (www/offline.js).
// - activate: delete every other cache of this site, so no stale wasm or JS lingers.
// - fetch: cache first for the precached files, network for anything else.
const BUILD = "dev"; // build-web
const VERSION = "0.0.0"; // build-web
const PRECACHE = []; // build-web
const OPTIONAL = []; // build-web

const SCOPE = self.registration.scope;
const SCOPE_PATH = new URL(SCOPE).pathname;
// Two copies of the site on one origin (different sub-paths) share the Cache API: the scope
// in the name keeps each one's clean-up to its own caches.
const PREFIX = `trackride@${SCOPE_PATH}#`;
const CACHE = `${PREFIX}${BUILD}`;

const inScope = (path) => new URL(path, SCOPE).href;

async function precache() {
  const cache = await caches.open(CACHE);
  await cache.addAll(PRECACHE.map((p) => new Request(inScope(p), { cache: "reload" })));
  // The documentation the page links to: nice to have offline, not worth failing over.
  await Promise.all(
    OPTIONAL.map(async (p) => {
      try {
        const res = await fetch(new Request(inScope(p), { cache: "reload" }));
        if (res.ok) await cache.put(inScope(p), res);
      } catch {
        // Not deployed with the site, or the network dropped: the page does not need it.
      }
    }),
  );
  // A deploy caught half-way would mix two builds under one name; refuse it, the browser
  // tries again on a later visit.
  const stamp = await (await cache.match(inScope("www/build.json")))?.json();
  if (stamp?.build !== BUILD) {
    await caches.delete(CACHE);
    throw new Error(`trackride ${VERSION}: the server's build.json is ${stamp?.build}, not ${BUILD}`);
  }
}

self.addEventListener("install", (event) => {
  event.waitUntil(
    precache().then(() => {
      // Nothing runs from an older cache yet: take over straight away.
      if (!self.registration.active) return self.skipWaiting();
      return undefined;
    }),
  );
});

self.addEventListener("activate", (event) => {
  event.waitUntil(
    (async () => {
      for (const key of await caches.keys()) {
        if (key.startsWith(PREFIX) && key !== CACHE) await caches.delete(key);
      }
      await self.clients.claim();
    })(),
  );
});

self.addEventListener("message", (event) => {
  if (event.data?.type === "skip-waiting") self.skipWaiting();
});

async function respond(request) {
  const url = new URL(request.url);
  url.hash = "";
  let key = url.href;
  if (request.mode === "navigate") {
    // The site root and index.html (with any query) are the one page.
    const rest = url.pathname.slice(SCOPE_PATH.length);
    if (rest === "" || rest === "index.html") key = inScope("index.html");
  }
  const cache = await caches.open(CACHE);
  const hit = await cache.match(key);
  return hit ?? fetch(request);
}

self.addEventListener("fetch", (event) => {
  const { request } = event;
  if (request.method !== "GET" || !request.url.startsWith(SCOPE)) return;
  event.respondWith(respond(request));
});

#!/usr/bin/env node
// A static file server for web/ on 127.0.0.1 that can send slowly.
//
//   node web/serve.mjs [--port 8000] [--rate 8000] [--root web] [--mount /layer/=DIR ...]
//
// --rate B sends every file at about B bytes a second (in pieces of B/20 bytes), so that
// progressive formats can be watched arriving; `?rate=B` on a URL overrides it for one
// request (0: at once). The tests import startServer and stop a response at chosen byte
// counts (`plan`). `--mount PREFIX=DIR` serves DIR under PREFIX (a terrain layer beside
// the page). A .terrain tile stored gzip-compressed (as cesium-terrain-builder and
// codec.tiles.terrain store them) goes out with Content-Encoding: gzip, as Cesium expects.
import http from 'node:http';
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const TYPES = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript', '.mjs': 'text/javascript',
  '.css': 'text/css', '.json': 'application/json', '.tri': 'application/octet-stream',
  '.terrain': 'application/vnd.quantized-mesh', '.wasm': 'application/wasm',
  '.jpg': 'image/jpeg', '.png': 'image/png', '.webp': 'image/webp', '.svg': 'image/svg+xml',
};

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const GZIP = [0x1f, 0x8b];

/** The directory and the path inside it of URL path `rel`: the longest mount that
 * prefixes it, else the root. */
function place(rel, base, mounts) {
  let best = null;
  for (const prefix of Object.keys(mounts)) {
    if (rel.startsWith(prefix) && (!best || prefix.length > best.length)) best = prefix;
  }
  return best ? [path.resolve(mounts[best]), '/' + rel.slice(best.length)] : [base, rel];
}

/**
 * Start serving `root` (and each `mounts` directory under its URL prefix). `plan(urlPath, query)` may return {stops: [k1, k2, ...], wait(k)}: the
 * response then sends its first k1 bytes, awaits wait(k1), sends up to k2, and so on.
 * `onRequest(urlPath, status)` hears of every request. Resolves to {url, close()}.
 */
export function startServer({ root, port = 0, rate = 0, plan = null, mounts = {}, onRequest = null } = {}) {
  const base = path.resolve(root);
  const server = http.createServer({ noDelay: true }, async (req, res) => {
    try {
      const url = new URL(req.url, 'http://localhost');
      let rel = decodeURIComponent(url.pathname);
      if (rel.endsWith('/')) rel += 'index.html';
      const [dir, inside] = place(rel, base, mounts);
      const file = path.resolve(dir, '.' + inside);
      if (file !== dir && !file.startsWith(dir + path.sep)) {
        res.writeHead(403).end();
        if (onRequest) onRequest(rel, 403);
        return;
      }
      let body;
      try {
        body = await readFile(file);
      } catch {
        res.writeHead(404, { 'content-type': 'text/plain' }).end(`${rel}: not found\n`);
        if (onRequest) onRequest(rel, 404);
        return;
      }
      if (onRequest) onRequest(rel, 200);
      const ext = path.extname(file);
      const gzipped = ext === '.terrain' && body[0] === GZIP[0] && body[1] === GZIP[1];
      res.writeHead(200, {
        'content-type': TYPES[ext] || 'application/octet-stream',
        'content-length': body.length,
        'cache-control': 'no-store',
        ...(gzipped ? { 'content-encoding': 'gzip' } : {}),
      });
      const bytesPerSecond = url.searchParams.has('rate') ? Number(url.searchParams.get('rate')) : rate;
      const steps = plan ? plan(rel, url.search) : null;
      let sent = 0;
      const send = async (end) => {
        const piece = bytesPerSecond > 0 ? Math.max(1, Math.round(bytesPerSecond / 20)) : end - sent;
        while (sent < end) {
          const n = Math.min(piece, end - sent);
          if (!res.write(body.subarray(sent, sent + n))) await new Promise((r) => res.once('drain', r));
          sent += n;
          if (bytesPerSecond > 0 && sent < body.length) await sleep((1000 * n) / bytesPerSecond);
        }
      };
      for (const stop of steps ? steps.stops : []) {
        await send(Math.min(stop, body.length));
        await steps.wait(stop);
      }
      await send(body.length);
      res.end();
    } catch (error) {
      res.destroy(error);
    }
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(port, '127.0.0.1', () => {
      const { port: p } = server.address();
      const close = () => new Promise((r) => { server.close(r); server.closeAllConnections(); });
      resolve({ url: `http://127.0.0.1:${p}`, close });
    });
  });
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const args = process.argv.slice(2);
  const opt = (name, fallback) => {
    const i = args.indexOf(`--${name}`);
    return i >= 0 ? args[i + 1] : fallback;
  };
  const here = path.dirname(fileURLToPath(import.meta.url));
  const mounts = {};
  args.forEach((arg, i) => {
    if (arg !== '--mount') return;
    const [prefix, dir] = args[i + 1].split('=');
    mounts[prefix.endsWith('/') ? prefix : prefix + '/'] = dir;
  });
  const { url } = await startServer({
    root: opt('root', here), port: Number(opt('port', 8000)), rate: Number(opt('rate', 0)), mounts,
  });
  console.log(`serving ${opt('root', here)} at ${url}/ (rate ${opt('rate', 0) || 'unlimited'} B/s); demo: ${url}/demo.html`);
}

// A terrain layer served beside testing/globe.html (the repository at /, the layer at
// /layer/), and Debian's chromium with WebGL through SwiftShader (software: no GPU
// needed), for the terrain test and the screenshot script.
import { execFileSync } from 'node:child_process';
import { existsSync } from 'node:fs';
import path from 'node:path';
import { chromium } from 'playwright-core';
import { CHROMIUM } from '../browser/chromium.mjs';
import { startServer } from '../serve.mjs';
import { PYTHON, ROOT } from './python.mjs';

/** Write testing/terrain_layer.py's synthetic DEM layer into `dir` (which must not exist
 * or be empty); its JSON answer: bounds, maxZoom, tile, maxError, samples. */
export function writeLayer(dir, args = []) {
  if (!existsSync(PYTHON)) throw new Error(`${PYTHON} is missing: run tools/test.sh once to create the venv`);
  const script = path.join(ROOT, 'web', 'testing', 'terrain_layer.py');
  return JSON.parse(execFileSync(PYTHON, [script, dir, ...args], { encoding: 'utf8', maxBuffer: 1 << 26 }));
}

/** {page, server, requests, close}: `requests` lists every URL path the server was asked
 * for (with its status), in order. */
export async function openGlobe(layerDir, { width = 800, height = 600 } = {}) {
  if (!existsSync(CHROMIUM)) throw new Error(`${CHROMIUM} missing: apt-get install chromium (tools/test.sh does)`);
  const requests = [];
  const server = await startServer({
    root: ROOT, mounts: { '/layer/': layerDir }, onRequest: (rel, status) => requests.push([rel, status]),
  });
  const browser = await chromium.launch({
    executablePath: CHROMIUM,
    args: ['--no-sandbox', '--disable-dev-shm-usage', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--ignore-gpu-blocklist'],
  });
  const page = await browser.newPage({ deviceScaleFactor: 1, viewport: { width, height } });
  page.on('pageerror', (e) => console.error('page error:', e));
  await page.goto(`${server.url}/web/testing/globe.html`);
  await page.waitForFunction(() => window.ready === true);
  const close = async () => { await browser.close(); await server.close(); };
  return { page, server, requests, close, layerUrl: `${server.url}/layer/` };
}

// A terrain layer served beside testing/globe.html (the repository at /, the layer at
// /layer/), and Debian's chromium with WebGL through SwiftShader (software: no GPU
// needed), for the terrain test and the screenshot script.
import { existsSync } from 'node:fs';
import { chromium } from 'playwright-core';
import { startServer } from '../serve.mjs';
import { ROOT } from './python.mjs';

export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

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

// Debian's chromium driven by playwright-core (no browser download), and the static
// server of serve.mjs over the repository, for the browser test and the benchmark.
import { existsSync } from 'node:fs';
import { chromium } from 'playwright-core';
import { startServer } from '../serve.mjs';
import { ROOT } from '../testing/python.mjs';

export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

/** {browser, page, server}: a page at web/browser/page.html, modules loaded. */
export async function openPage({ plan = null } = {}) {
  if (!existsSync(CHROMIUM)) throw new Error(`${CHROMIUM} missing: apt-get install chromium (tools/test.sh does)`);
  const server = await startServer({ root: ROOT, plan });
  const browser = await chromium.launch({
    executablePath: CHROMIUM,
    args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage'],
  });
  const page = await browser.newPage({ deviceScaleFactor: 1, viewport: { width: 1200, height: 900 } });
  page.on('pageerror', (e) => console.error('page error:', e));
  await page.goto(`${server.url}/web/browser/page.html`);
  await page.waitForFunction(() => window.ready === true);
  const close = async () => { await browser.close(); await server.close(); };
  return { browser, page, server, close };
}

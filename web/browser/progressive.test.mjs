// <tri-img> in Chromium over a server that stops at chosen byte counts: after each stop
// the canvas must hold exactly the reference decoder's picture of that prefix (mapped
// to RGBA as display.js documents), and the decoder's samples its MD5.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { createHash } from 'node:crypto';
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { openPage } from './chromium.mjs';
import { ROOT, pythonDecode } from '../testing/python.mjs';
import { toRGBA } from '../display.js';
import { readHeader } from '../tri.js';

// TRI_BROWSER_FILES="dir/a.tri dir/b.tri" (paths in the repository) tries other files
const FILES = (process.env.TRI_BROWSER_FILES || ['gray8-moon.tri', 'rgb8-astronaut.tri',
  'gray16-moon.tri', 'f32-dem.tri'].map((f) => `tests/data/conformance/${f}`).join(' ')).split(' ');
const REL = (name) => `/${name}`;
const TYPES = { uint8: ['u8', Uint8Array], uint16: ['u16', Uint16Array], int16: ['i16', Int16Array],
  float32: ['f32', Float32Array], float64: ['f64', Float64Array] };

// The server stops `current` at each of `stops` and waits for `release`.
const gate = { name: null, stops: [], reached: null, release: null };
let session;

before(async () => {
  session = await openPage({
    plan: (rel) => (rel === REL(gate.name) ? {
      stops: gate.stops,
      wait: (k) => new Promise((resolve) => { gate.release = resolve; gate.reached(k); }),
    } : null),
  });
});

after(async () => { if (session) await session.close(); });

function stopsFor(bytes) {
  const s = readHeader(bytes).streamStart;
  const n = bytes.length;
  const ks = new Set([3, s - 1, s, s + 4, s + 5, s + 6, n - 5, n - 4, n - 1]);
  for (let i = 1; i <= 6; i++) ks.add(s + Math.round(((n - 4 - s) * i) / 7));
  return [...ks].filter((k) => k > 0 && k < n).sort((a, b) => a - b);
}

/** The canvas RGBA and the element's last picture (samples in base64), from the page. */
function readElement(page) {
  return page.evaluate(() => {
    const el = document.querySelector('tri-img');
    const pic = el.picture;
    if (!pic) return { bytes: el.bytesReceived, picture: null };
    const c = el.canvas;
    const rgba = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const b64 = (a) => {
      const u = new Uint8Array(a.buffer, a.byteOffset, a.byteLength);
      let s = '';
      for (let i = 0; i < u.length; i += 0x8000) s += String.fromCharCode(...u.subarray(i, i + 0x8000));
      return btoa(s);
    };
    return { bytes: el.bytesReceived, canvas: [c.width, c.height], rgba: b64(rgba),
      pixels: b64(pic.pixels), points: pic.points, truncated: pic.truncated };
  });
}

for (const name of FILES) {
  test(`${name}: the canvas after each stop is the reference picture of that prefix`, { timeout: 120000 }, async () => {
    const file = path.join(ROOT, name);
    const bytes = readFileSync(file);
    const stops = stopsFor(bytes);
    const refs = pythonDecode([{ file, prefixes: [...stops, bytes.length], raw: true }]);
    const { page } = session;
    gate.name = name;
    gate.stops = stops;
    let reached = new Promise((r) => { gate.reached = r; });
    const { width, height } = readHeader(bytes);
    await page.evaluate(({ src, width, height }) => {
      document.body.innerHTML = '';
      const el = document.createElement('tri-img');
      el.style.width = `${width}px`;
      el.style.height = `${height}px`;
      el.addEventListener('load', () => { el.dataset.loaded = '1'; });
      el.src = src;
      document.body.append(el);
    }, { src: REL(name), width, height });
    let pictures = 0;
    for (const [i, k] of [...stops, bytes.length].entries()) {
      if (k < bytes.length) assert.equal(await reached, k);
      await page.waitForFunction((k) => document.querySelector('tri-img').bytesReceived === k, k);
      if (k === bytes.length) await page.waitForFunction(() => document.querySelector('tri-img').dataset.loaded === '1');
      const got = await readElement(page);
      const ref = refs[i];
      assert.equal(ref.k, k);
      if (!ref.md5) {
        assert.equal(got.picture, null, `${name}[:${k}]: a picture where the reference has none (${ref.error})`);
      } else {
        pictures++;
        const [sampleType, Array_] = TYPES[ref.dtype];
        const raw = Buffer.from(ref.raw, 'base64');
        const samples = new Array_(raw.buffer, raw.byteOffset, raw.byteLength / Array_.BYTES_PER_ELEMENT);
        const channels = ref.shape[2] ?? 1;
        const expect = toRGBA({ width, height, channels, sampleType, pixels: samples });
        assert.deepEqual(got.canvas, [width, height]);
        const rgba = Buffer.from(got.rgba, 'base64');
        assert.ok(rgba.equals(Buffer.from(expect.buffer)), `${name}[:${k}]: canvas differs`);
        const md5 = createHash('md5').update(Buffer.from(got.pixels, 'base64')).digest('hex');
        assert.equal(md5, ref.md5, `${name}[:${k}]: samples differ`);
        assert.equal(got.truncated, k < bytes.length);
      }
      if (k < bytes.length) {
        reached = new Promise((r) => { gate.reached = r; });
        gate.release();
      }
    }
    assert.ok(pictures >= 6, `${pictures} pictures checked`);
  });
}

for (const observer of ['reporting', 'silent']) {
test(`an element with its own size paints the picture scaled to it (ResizeObserver ${observer})`, { timeout: 60000 }, async () => {
  const { page } = session;
  gate.name = null;
  const painted = await page.evaluate(async ([src, silent]) => {
    document.body.innerHTML = '';
    // a file that arrives before the observer's first report (a loaded machine delays it)
    const real = window.ResizeObserver;
    if (silent) window.ResizeObserver = class { observe() {} disconnect() {} };
    const el = document.createElement('tri-img');
    el.style.width = '200px';
    el.style.height = '150px';
    const loaded = new Promise((resolve, reject) => {
      el.addEventListener('load', resolve);
      el.addEventListener('error', (e) => reject(new Error(String(e.detail.error))));
    });
    el.src = src;
    document.body.append(el);
    window.ResizeObserver = real;
    await loaded;
    const c = el.canvas;
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let lit = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i + 3] === 255) lit++;
    return { size: [c.width, c.height], lit, complete: el.complete };
  }, [REL(FILES[1] ?? FILES[0]), observer === 'silent']);
  assert.deepEqual(painted.size, [200, 150]);
  assert.equal(painted.lit, 200 * 150);
  assert.equal(painted.complete, true);
});
}

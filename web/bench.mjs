#!/usr/bin/env node
// Decode speed of tri.js in Chromium against the browser's own createImageBitmap of PNG
// and WebP (lossless) of the same image, and the cost of the exact-arithmetic fallbacks.
//
//   node web/bench.mjs [--runs 15] [--out docs/bench_web.md]
//
// Inputs come from web/testing/pyfix.py (camera at 1% of the pixels; a 2048x2048 gray
// image, astronaut's luma upscaled, at 1%), written to web/.scratch/bench/. Each figure
// is the best of --runs timed runs after two warm-up runs, the decoders' runs
// interleaved in the same page (the best is the least disturbed by a busy machine; the
// medians are reported too).
import { mkdirSync, writeFileSync, readFileSync } from 'node:fs';
import path from 'node:path';
import os from 'node:os';
import { openPage, CHROMIUM } from './browser/chromium.mjs';
import { ROOT, pythonAssets } from './testing/python.mjs';
import { decode, decodeMesh, stats } from './tri.js';
import { writeTri, rng, randomLevels } from './testing/encoder.mjs';

const args = process.argv.slice(2);
const opt = (name, fallback) => (args.includes(`--${name}`) ? args[args.indexOf(`--${name}`) + 1] : fallback);
const RUNS = Number(opt('runs', 25));
const OUT = path.resolve(ROOT, opt('out', 'docs/bench_web.md'));
const DIR = path.join(ROOT, 'web', '.scratch', 'bench');

mkdirSync(DIR, { recursive: true });
process.stderr.write('making the inputs (web/testing/pyfix.py assets)\n');
pythonAssets(DIR);

const { page, browser, close } = await openPage();
const version = browser.version();

/** Median times (ms) of each decoder on one image, measured in the page. */
async function measure(name) {
  return page.evaluate(async ({ name, runs }) => {
    const get = async (ext) => new Uint8Array(await (await fetch(`/web/.scratch/bench/${name}.${ext}`)).arrayBuffer());
    const [tri, png, webp] = await Promise.all([get('tri'), get('png'), get('webp')]);
    const median = (xs) => xs.sort((a, b) => a - b)[xs.length >> 1];
    const canvas = document.createElement('canvas');
    const pic = window.tri.decode(tri);
    canvas.width = pic.width;
    canvas.height = pic.height;
    const ctx = canvas.getContext('2d');
    const bitmap = (bytes, type) => async () => {
      const b = await createImageBitmap(new Blob([bytes], { type }));
      b.close();
    };
    const jobs = {
      tri: () => window.tri.decode(tri),
      triPaint: () => {
        const p = window.tri.decode(tri);
        ctx.putImageData(new ImageData(window.display.toRGBA(p), p.width, p.height), 0, 0);
      },
      png: bitmap(png, 'image/png'),
      webp: bitmap(webp, 'image/webp'),
    };
    // runs interleaved, so that a busy machine slows every decoder alike
    const times = Object.fromEntries(Object.keys(jobs).map((k) => [k, []]));
    for (let i = 0; i < runs + 2; i++) {
      for (const [k, fn] of Object.entries(jobs)) {
        const t = performance.now();
        await fn();
        if (i >= 2) times[k].push(performance.now() - t);
      }
    }
    return {
      width: pic.width, height: pic.height, points: pic.points,
      bytes: { tri: tri.length, png: png.length, webp: webp.length },
      ...Object.fromEntries(Object.entries(times).map(([k, xs]) => [k, Math.min(...xs)])),
      median: Object.fromEntries(Object.entries(times).map(([k, xs]) => [k, median(xs)])),
    };
  }, { name, runs: RUNS });
}

const rows = [];
for (const name of ['camera', 'big2048']) {
  process.stderr.write(`timing ${name}\n`);
  rows.push({ name, ...(await measure(name)) });
}
await close();

// Exact arithmetic at 16384-pixel sides: how often the incircle test needs BigInt, and
// what a whole mesh costs with the fallback against the same points at a quarter scale
// (where binary64 is always exact). Node's V8, the same engine as Chromium's.
function meshCost(side, grid) {
  const random = rng(4);
  const cells = Math.ceil(side / grid) ** 2;
  const levels = randomLevels(random, cells, 20000, 4, [0, Math.ceil(side / grid) - 1, cells - Math.ceil(side / grid), cells - 1]);
  const file = writeTri({ width: side, height: side, grid, levels });
  const before = { ...stats };
  const xs = [];
  for (let i = 0; i < 7; i++) {
    const t = performance.now();
    decodeMesh(file, { maxPixels: Infinity });
    xs.push(performance.now() - t);
  }
  const n = 7;
  return { side, ms: xs.sort((a, b) => a - b)[3],
    incircle: (stats.incircle - before.incircle) / n, big: (stats.incircleBig - before.incircleBig) / n,
    planeBig: (stats.planeBig - before.planeBig) / n };
}
// CPU time of the same decodes in node (same V8): unlike the wall clock above, it does not
// grow with the machine's load (a long decode is preempted more than a short one).
function cpuTime(name) {
  const bytes = readFileSync(path.join(DIR, `${name}.tri`));
  const xs = [];  // the median: user time is counted in scheduler ticks
  for (let i = 0; i < RUNS; i++) {
    const t = process.cpuUsage();
    decode(bytes);
    xs.push(process.cpuUsage(t).user / 1000);
  }
  return xs.sort((a, b) => a - b)[xs.length >> 1];
}
const cpu = Object.fromEntries(['camera', 'big2048'].map((n) => [n, cpuTime(n)]));
process.stderr.write('timing the exact fallbacks\n');
const exact = [meshCost(16384, 64), meshCost(4096, 16)];

// The plane fallback at its worst: vertex values near 2^31 (an i16 file whose samples
// all clip) make every row of the big triangles start in BigInt; the same points with
// small values never do. Decode (picture included) of a 4096x2048 image, 300 points.
function planeCost(big) {
  const random = rng(6);
  const W = 4096, H = 2048;
  const levels = randomLevels(random, W * H, 300, 2, [0, W - 1, (H - 1) * W, W * H - 1]);
  const z = big ? 2 ** 31 - 1 : 100;
  const residuals = [[z], [-z], [-z], [z]];
  const file = writeTri({ width: W, height: H, sampleCode: 2, levels, residuals });
  const before = stats.planeBig;
  const xs = [];
  for (let i = 0; i < 5; i++) {
    const t = performance.now();
    decode(file);
    xs.push(performance.now() - t);
  }
  return { ms: xs.sort((a, b) => a - b)[2], rows: (stats.planeBig - before) / 5 };
}
const planes = [planeCost(false), planeCost(true)];

const f = (x) => x.toFixed(1);
const table = [
  '| image | pixels | points | .tri bytes | tri.js decode | decode + paint | PNG createImageBitmap | WebP createImageBitmap | tri.js / PNG (medians) |',
  '|---|---|---|---|---|---|---|---|---|',
  ...rows.map((r) => `| ${r.name} | ${r.width}x${r.height} | ${r.points} | ${r.bytes.tri} | ${f(r.tri)} ms | ${f(r.triPaint)} ms | ${f(r.png)} ms (${r.bytes.png} B) | ${f(r.webp)} ms (${r.bytes.webp} B) | ${(r.tri / r.png).toFixed(2)} (${(r.median.tri / r.median.png).toFixed(2)}) |`),
];
const exactTable = [
  '| image side | points | incircle tests | of which BigInt | BigInt planes | decodeMesh |',
  '|---|---|---|---|---|---|',
  ...exact.map((e) => `| ${e.side} | 20004 | ${Math.round(e.incircle)} | ${Math.round(e.big)} (${((100 * e.big) / e.incircle).toFixed(3)}%) | ${Math.round(e.planeBig)} | ${f(e.ms)} ms |`),
];
console.log(table.join('\n'));
console.log(`tri.js decode, CPU time in node: camera ${f(cpu.camera)} ms, big2048 ${f(cpu.big2048)} ms`);
console.log();
console.log(exactTable.join('\n'));
console.log(`planes: ${f(planes[0].ms)} ms small values, ${f(planes[1].ms)} ms near 2^31 (${Math.round(planes[1].rows)} BigInt row starts)`);

const md = `# tri.js decode speed in Chromium

Written by \`node web/bench.mjs\`: the best of ${RUNS} runs after two warm-up runs, the
decoders' runs interleaved in one page (${version} headless, software rendering,
${os.cpus().length} cores shared with other jobs, load average ${os.loadavg()[0].toFixed(1)} at the end, ${os.cpus()[0].model}).
The last column also gives the ratio of the medians.

- **tri.js decode**: \`decode(bytes)\`, header to samples (a Uint8Array of gray values).
- **decode + paint**: the same, then the RGBA conversion of \`display.js\` and
  \`putImageData\` onto a canvas of the image's size (what \`<tri-img>\` does per picture).
- **createImageBitmap**: the browser's own decoder on a Blob of the lossless PNG (Pillow)
  or WebP (Pillow, lossless) of the same image, until the bitmap's promise resolves.
- Inputs: \`web/testing/pyfix.py assets\`: camera (skimage, 512x512) encoded by the
  reference encoder at 1% of the pixels (default effort), and a 2048x2048 gray image
  (astronaut's luma, upscaled) at 1% with effort 0.

${table.join('\n')}

Goal: within 2x of the PNG decode (the last column at most 2). The wall-clock figures
grow with the machine's load, and more for a long decode than a short one (it is
preempted more often); the CPU time of tri.js's decode in node (same V8, user time, median
of ${RUNS}): camera ${f(cpu.camera)} ms, big2048 ${f(cpu.big2048)} ms.

## Exact arithmetic

The incircle test is computed in binary64 with a proven error bound and recomputed in
BigInt only when the bound cannot decide the sign (an exact binary64 evaluation covers
every case where the terms stay below 2^53, which includes every image of sides up to
about 5000 pixels). Plane values fall back to BigInt only when the numerator bound
\`(2 max|z| + 1) D\` reaches 2^53. Counted over one \`decodeMesh\` of 20004 random points
on the grid of a 16384x16384 image, against the same count of points at 4096x4096 (node
${process.version}, the same V8 as Chromium):

${exactTable.join('\n')}

Plane values at their worst for the fallback: a 4096x2048 i16 file of 300 random points
whose corners are +-(2^31 - 1) (every sample clips) takes ${f(planes[1].ms)} ms to decode,
${Math.round(planes[1].rows)} row starts and predictions in BigInt, against ${f(planes[0].ms)} ms with
corners of +-100 (${Math.round(planes[0].rows)} in BigInt).
`;
writeFileSync(OUT, md);
process.stderr.write(`wrote ${path.relative(ROOT, OUT)}\n`);

// web/ as the npm package tri-codec: `npm pack` gives the modules, their type
// declarations and the README, nothing else; each declaration file declares every export
// of its module; and TypeScript, resolving the package through its `exports`, accepts a
// consumer that uses the API (typescript from web/node_modules, which run-tests.sh installs;
// the browser's own lib.dom.d.ts is not checked, the package's declarations are).
import { test, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { ROOT } from '../testing/python.mjs';
import * as tri from '../tri.js';
import * as display from '../display.js';

const WEB = path.join(ROOT, 'web');
const MODULES = ['tri', 'tri-img', 'display', 'tri-terrain'];
const TSC = path.join(WEB, 'node_modules', 'typescript', 'bin', 'tsc');

/** Names a module's source exports (export class/function/const/let NAME). */
function sourceExports(file) {
  const text = readFileSync(path.join(WEB, file), 'utf8');
  return [...text.matchAll(/^export\s+(?:async\s+)?(?:class|function\*?|const|let)\s+(\w+)/gm)].map((m) => m[1]);
}

function declared(file) {
  const text = readFileSync(path.join(WEB, file), 'utf8');
  return new Set([...text.matchAll(/^export\s+(?:declare\s+)?(?:class|function|const|let|interface|type)\s+(\w+)/gm)].map((m) => m[1]));
}

// one pack for every test, into a folder removed at the end
const DIR = mkdtempSync(path.join(os.tmpdir(), 'tri-pack-'));
after(() => rmSync(DIR, { recursive: true, force: true }));
const packed = JSON.parse(execFileSync('npm', ['pack', '--json', '--pack-destination', DIR],
  { cwd: WEB, encoding: 'utf8' }))[0];

test('npm pack gives the modules, their declarations, the README and package.json', () => {
  const pkg = JSON.parse(readFileSync(path.join(WEB, 'package.json'), 'utf8'));
  assert.equal(packed.name, pkg.name);
  assert.equal(pkg.private, undefined);
  const files = packed.files.map((f) => f.path).sort();
  const expect = ['README.md', 'package.json', ...MODULES.flatMap((m) => [`${m}.js`, `${m}.d.ts`])].sort();
  assert.deepEqual(files, expect);
  for (const [key, entry] of Object.entries(pkg.exports)) {
    if (typeof entry === 'string') continue;
    assert.ok(files.includes(entry.types.slice(2)) && files.includes(entry.default.slice(2)), key);
  }
});

test('each declaration file declares every export of its module', () => {
  const live = { tri: Object.keys(tri), display: Object.keys(display) };
  for (const m of MODULES) {
    const names = sourceExports(`${m}.js`);
    assert.ok(names.length > 0, m);
    if (live[m]) assert.deepEqual([...names].sort(), [...live[m]].sort(), `${m}.js: the parse misses an export`);
    const types = declared(`${m}.d.ts`);
    for (const name of names) assert.ok(types.has(name), `${m}.d.ts does not declare ${name}`);
  }
});

test('TypeScript type-checks a consumer of the packed package', () => {
  assert.ok(existsSync(TSC), `${TSC} missing: web/run-tests.sh installs web/node_modules (npm ci)`);
  const dir = DIR, info = packed;
  const home = path.join(dir, 'node_modules', info.name);
  mkdirSync(home, { recursive: true });
  execFileSync('tar', ['-xzf', path.join(dir, info.filename), '-C', home, '--strip-components=1']);
  writeFileSync(path.join(dir, 'package.json'), '{"type": "module"}');
  writeFileSync(path.join(dir, 'use.ts'), `
import { decode, decodeMesh, decodeStream, TriDecoder, TriFormatError, readHeader, type Picture } from '${info.name}';
import { toRGBA } from '${info.name}/display';
import { TriImg } from '${info.name}/tri-img';
import { TriTerrainProvider, quantizeTile } from '${info.name}/tri-terrain';
export async function show(bytes: Uint8Array, body: ReadableStream<Uint8Array>): Promise<number> {
  const pic: Picture = decode(bytes, { maxPixels: 1 << 20 });
  const rgba: Uint8ClampedArray = toRGBA(pic, [0, 255]);
  for await (const p of decodeStream(body)) if (p.truncated) break;
  const dec = new TriDecoder();
  dec.push(bytes)?.pixels;
  try { readHeader(bytes); } catch (e) { if (e instanceof TriFormatError && e.rule === 'header-crc') return -1; }
  const el = document.createElement('tri-img');
  const img: TriImg = el;
  img.addEventListener('tri-progress', (e) => console.log(e.detail.points));
  const terrain: TriTerrainProvider = await TriTerrainProvider.fromUrl('layer/', { requestVertexNormals: true });
  const tile = quantizeTile(decodeMesh(bytes), readHeader(bytes));
  return rgba.length + img.naturalWidth + (dec.header?.width ?? 0) + tile.indices.length + terrain.getLevelMaximumGeometricError(0);
}
// @ts-expect-error: not a rule of the spec
const bad: TriFormatError['rule'] = 'no-such-rule';
`);
  execFileSync(process.execPath, [TSC, '--noEmit', '--strict', '--target', 'es2022', '--lib', 'es2022,dom,dom.iterable',
    '--module', 'nodenext', '--moduleResolution', 'nodenext', '--skipDefaultLibCheck', path.join(dir, 'use.ts')], { cwd: dir, encoding: 'utf8' });
});

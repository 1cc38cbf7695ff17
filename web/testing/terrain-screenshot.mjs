#!/usr/bin/env node
// A picture of a CesiumJS globe over a terrain layer (tools/bench_terrain.py calls it):
//
//   node web/testing/terrain-screenshot.mjs DIR OUT.png [--provider tri|quantized-mesh]
//        [--width 1200] [--height 800] [--pitch -40] [--exaggeration 1] [--timeout 60000]
//
// DIR is a layer written by codec.tiles.terrain (layer.json, z/x/y.tri, z/x/y.terrain);
// the camera looks at its "bounds" from `pitch` degrees (-90: straight down), lit from the
// north-west, in Debian's chromium with software WebGL (SwiftShader). Prints one JSON
// line: provider, tiles (how many the globe requested), bytes (their sizes as served:
// .terrain gzipped), levels (the z of each), ms (until every tile in view loaded),
// tilesLoaded (false: the timeout came first).
import { readFileSync, statSync } from 'node:fs';
import path from 'node:path';
import { openGlobe } from './globe.mjs';

const USAGE = 'usage: terrain-screenshot.mjs DIR OUT.png [--provider tri|quantized-mesh] [--width W] [--height H] '
  + '[--pitch DEG] [--exaggeration X] [--timeout MS]';
const EXT = { tri: '.tri', 'quantized-mesh': '.terrain' };

function parse(argv) {
  const positional = [];
  const opts = { provider: 'tri', width: 1200, height: 800, pitch: -40, exaggeration: 1, timeout: 60000 };
  for (let i = 0; i < argv.length; i++) {
    if (!argv[i].startsWith('--')) { positional.push(argv[i]); continue; }
    const name = argv[i].slice(2);
    if (!(name in opts) || i + 1 >= argv.length) throw new Error(`${argv[i]}: unknown option or no value\n${USAGE}`);
    opts[name] = name === 'provider' ? argv[++i] : Number(argv[++i]);
    if (name !== 'provider' && !Number.isFinite(opts[name])) throw new Error(`--${name} takes a number\n${USAGE}`);
  }
  if (positional.length !== 2) throw new Error(USAGE);
  if (!(opts.provider in EXT)) throw new Error(`--provider ${opts.provider}: tri or quantized-mesh`);
  return { dir: path.resolve(positional[0]), out: path.resolve(positional[1]), ...opts };
}

async function main() {
  const args = parse(process.argv.slice(2));
  const layer = JSON.parse(readFileSync(path.join(args.dir, 'layer.json'), 'utf8'));
  if (!Array.isArray(layer.bounds) || layer.bounds.length !== 4) throw new Error(`${args.dir}/layer.json has no "bounds"`);
  const globe = await openGlobe(args.dir, { width: args.width, height: args.height });
  try {
    const shown = await globe.page.evaluate(([kind, bounds, options]) => window.globe.show('/layer/', kind, bounds, options),
      [args.provider, layer.bounds, { pitch: args.pitch, exaggeration: args.exaggeration, timeout: args.timeout }]);
    if (shown.errors.length) throw new Error(`tile errors: ${shown.errors.join('; ')}`);
    await globe.page.screenshot({ path: args.out });
    const ext = EXT[args.provider];
    const tiles = globe.requests.filter(([rel, status]) => rel.startsWith('/layer/') && rel.endsWith(ext) && status === 200)
      .map(([rel]) => rel.slice('/layer/'.length));
    const bytes = tiles.reduce((sum, rel) => sum + statSync(path.join(args.dir, rel)).size, 0);
    console.log(JSON.stringify({
      provider: args.provider, tiles: tiles.length, bytes, levels: tiles.map((rel) => Number(rel.split('/')[0])),
      ms: shown.ms, tilesLoaded: shown.tilesLoaded, out: args.out,
    }));
  } finally {
    await globe.close();
  }
}

main().catch((error) => {
  console.error(error.message);
  process.exit(1);
});

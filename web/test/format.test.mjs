// Container, header and stream rules (sections 1-4, 10) on files from the test encoder.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { decode, decodeMesh, decodeStream, TriDecoder, TriFormatError, crc32 } from '../tri.js';
import { writeTri, fixCrcs, varint, RangeEncoder, rng, randomLevels } from '../testing/encoder.mjs';

const rejects = (rule, bytes, options) => {
  assert.throws(() => decode(bytes, options), (e) => e instanceof TriFormatError && e.rule === rule,
    `expected [${rule}]`);
};

const base = { width: 12, height: 9, levels: [[5, 30, 77], [14, 50]],
  residuals: [[10], [200], [30], [120], [3], [-4], [9], [0], [-1]] };

/** Offset of the stream in a file written by writeTri (the header is parsed back). */
function streamStart(bytes) {
  let pos = 4;
  const vint = () => { let v = 0, s = 1, b; do { b = bytes[pos++]; v += (b & 127) * s; s *= 128; } while (b & 128); return v; };
  vint(); vint();
  const layout = bytes[pos++];
  pos++;
  vint();
  if (((layout >> 2) & 7) >= 3) pos += 16; else { vint(); vint(); }
  const L = vint();
  for (let k = 0; k < L; k++) vint();
  if (layout & 64) {
    const E = vint();
    for (let e = 0; e < E; e++) { pos += 4; pos += vint(); }
  }
  vint();
  return pos + 4;
}

test('a valid file decodes; CRC-32 is that of zlib', () => {
  assert.equal(crc32(new TextEncoder().encode('123456789')), 0xcbf43926);
  const pic = decode(writeTri(base));
  assert.equal(pic.width, 12);
  assert.equal(pic.height, 9);
  assert.equal(pic.levels, 3);
  assert.equal(pic.truncated, false);
  assert.equal(pic.pixels.length, 108);
  assert.equal(pic.pixels[0], 10);
  assert.equal(pic.pixels[11], 200);
});

test('signature and version', () => {
  const good = writeTri(base);
  rejects('signature', Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]));
  rejects('signature', Uint8Array.from([1]));  // a first wrong byte is enough
  const v5 = Uint8Array.from(good); v5[3] = 5;
  rejects('version', v5);
  const v3 = Uint8Array.from([0x89, 0x54, 0x52, 0x49, 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 13]);
  assert.throws(() => decode(v3), (e) => e.rule === 'version' && /version-3/.test(e.message));
});

test('varints must be minimal and at most 5 bytes', () => {
  const good = writeTri(base);
  // width 12 as two bytes 0x8c 0x00: not minimal
  const long = Uint8Array.from([...good.slice(0, 4), 0x8c, 0x00, ...good.slice(5)]);
  rejects('varint', fixCrcs(long, streamStart(good) + 1));
  const six = Uint8Array.from([...good.slice(0, 4), 0x80, 0x80, 0x80, 0x80, 0x80, 0x01]);
  rejects('varint', six);
});

test('header ranges, point counts and value overflow', () => {
  rejects('header-range', writeTri({ ...base, width: 0, levels: [], residuals: null }));
  rejects('header-range', writeTri({ ...base, width: 16385, levels: [] }));
  rejects('header-range', writeTri({ ...base, metric: 12 }));
  rejects('header-range', writeTri({ ...base, layoutExtra: 128 }));
  rejects('header-range', writeTri({ ...base, sampleCode: 5 }));
  rejects('header-range', writeTri({ ...base, transform: 1 }));  // needs 3 channels
  rejects('header-range', writeTri({ ...base, grid: 0 }));
  rejects('header-range', writeTri({ ...base, levelPoints: [3, 0, 2] }));
  rejects('header-range', writeTri({ ...base, levelPoints: new Array(256).fill(1) }));
  rejects('too-many-points', writeTri({ ...base, levelPoints: [3, 2, 12 * 9] }));
  rejects('too-many-points', writeTri({ ...base, grid: 4, levelPoints: [10] }));  // 9 grid points
  rejects('value-overflow', writeTri({ ...base, step: 2 ** 31 + 1 }));
  rejects('value-overflow', writeTri({ ...base, sampleCode: 3, step: 2 ** 100, offset: 0 }));
  rejects('value-overflow', writeTri({ ...base, sampleCode: 4, step: 0, offset: 0 }));
  rejects('value-overflow', writeTri({ ...base, sampleCode: 4, step: 1, offset: Infinity }));
  decode(writeTri({ ...base, step: 2 ** 31 }));  // exactly 2^62 is allowed
});

test('chunks: ancillary kept, critical and malformed rejected', () => {
  const data = Uint8Array.from([1, 2, 3]);
  const pic = decode(writeTri({ ...base, chunks: [{ type: 'zzZZ', data }, { type: 'oRNT', data: [] }] }));
  assert.deepEqual(pic.chunks.map((c) => c.type), ['zzZZ', 'oRNT']);
  assert.deepEqual([...pic.chunks[0].data], [1, 2, 3]);
  rejects('chunk', writeTri({ ...base, chunks: [{ type: 'ZZZZ', data }] }));
  rejects('chunk', writeTri({ ...base, chunks: [{ type: 'zz1Z', data }] }));
});

test('CRCs and trailing data', () => {
  const good = writeTri(base);
  const s = streamStart(good);
  const head = Uint8Array.from(good); head[4] ^= 1;  // width changes, CRC no longer matches
  rejects('header-crc', head);
  const body = Uint8Array.from(good); body[s + 1] ^= 0x10;
  rejects('stream-crc', body);
  rejects('trailing-data', Uint8Array.from([...good, 0]));
  assert.throws(() => new TriDecoder().push(Uint8Array.from([...good, 0])), (e) => e.rule === 'trailing-data');
});

test('stream rules: position, value range, stream length', () => {
  // grid index 0 is the corner (0, 0)
  rejects('position', writeTri({ ...base, levels: [[0, 30]] }));
  // the last grid index is the corner (11, 8)
  rejects('position', writeTri({ ...base, levels: [[5], [107]] }));
  rejects('position', writeTri({ ...base, levels: [[5, 108]] }));
  rejects('position', writeTri({ ...base, levels: [[5, 30], [30]] }));  // a vertex already
  rejects('value-range', writeTri({ ...base, residuals: [[2 ** 31]] }));
  rejects('value-range', writeTri({ ...base, residuals: [[10], [2 ** 40]] }));
  // 46 unary ones: the decoder stops at k = 46
  rejects('value-range', writeTri({ ...base, residuals: [[2 ** 46]] }));
  // a stream with a byte more than the values need, or 5 bytes fewer
  const enc = writeTri({ ...base, trim: false });
  const s = streamStart(enc);
  const stream = enc.slice(s, enc.length - 4);
  rejects('stream-length', writeTri({ ...base, stream: Uint8Array.from([...stream, 7]) }));
  // one zero byte: the decoder reads zeros past it and runs out of its 4-byte allowance
  rejects('stream-length', writeTri({ width: 3, height: 3, channels: 4, stream: Uint8Array.from([0]) }));
  // trimming up to 4 zero bytes is allowed
  const z = new RangeEncoder(2);
  assert.ok(writeTri({ ...base, trim: true }).length <= enc.length);
  assert.ok(z.finish(false).length === 5);
});

test('prefixes: each decodes the points it holds, pushes agree with decode', () => {
  const random = rng(3);
  const levels = randomLevels(random, 30 * 20, 120, 4, [0, 29, 570, 599]);
  const residuals = Array.from({ length: 124 }, () => [Math.round((random() - 0.5) * 300)]);
  const bytes = writeTri({ width: 30, height: 20, levels, residuals });
  const whole = decode(bytes);
  const s = streamStart(bytes);
  const dec = new TriDecoder();
  let last = 0, pictures = 0;
  for (let k = 1; k <= bytes.length; k++) {
    const pic = dec.push(bytes.slice(k - 1, k));
    let ref = null;
    try { ref = decode(bytes.slice(0, k)); } catch (e) {
      assert.ok(e instanceof TriFormatError && e.rule === null, `prefix ${k}: ${e}`);
      assert.equal(pic, null);
      continue;
    }
    assert.equal(ref.truncated, k < bytes.length);
    assert.ok(ref.points >= last, 'points never go away');
    if (k < s + 5) assert.fail('a picture before the first five stream bytes');
    if (pic) {
      pictures++;
      assert.equal(pic.points, ref.points);
      assert.deepEqual(pic.pixels, ref.pixels);
      assert.ok(pic.points > last || k === bytes.length);
    } else {
      assert.equal(ref.points, last, `prefix ${k}: new points but no picture`);
    }
    last = ref.points;
  }
  assert.ok(pictures > 10);
  assert.equal(last, 124);
  assert.ok(dec.complete);
  const mesh = decodeMesh(bytes);
  assert.equal(mesh.points.length, 248);
  assert.deepEqual(decode(bytes.slice(0, bytes.length)).pixels, whole.pixels);
});

test('every corner value is kept exactly (lines, columns and a single pixel)', () => {
  const line = writeTri({ width: 40, height: 1, levels: [[7, 20]], residuals: [[0], [80], [40], [-3]] });
  const pic = decode(line);
  assert.equal(pic.pixels[0], 0);
  assert.equal(pic.pixels[39], 80);
  assert.equal(pic.pixels[7], 14 + 40);  // 80 * 7 / 39 = 14.36 -> 14, then the residual
  const col = decode(writeTri({ width: 1, height: 5, residuals: [[10], [20]] }));
  assert.deepEqual([...col.pixels], [10, 13, 15, 18, 20]);  // half up: 12.5 -> 13, 17.5 -> 18
  const one = decode(writeTri({ width: 1, height: 1, residuals: [[77]] }));
  assert.deepEqual([...one.pixels], [77]);
  rejects('too-many-points', writeTri({ width: 1, height: 1, levels: [[0]] }));
});

test('sample types and YCoCg-R', () => {
  const rgb = writeTri({ width: 2, height: 2, channels: 3, transform: 1,
    residuals: [[100, 20, -10], [0, 0, 0], [300, 0, 0], [-5, 0, 0]] });
  const px = decode(rgb).pixels;
  // Y=100, Co=20, Cg=-10: t = 100 - (-5) = 105, G = 95, B = 105 - 10 = 95, R = 115
  assert.deepEqual([...px.slice(0, 3)], [115, 95, 95]);
  assert.deepEqual([...px.slice(6, 9)], [255, 255, 255]);  // clipped
  assert.deepEqual([...px.slice(9, 12)], [0, 0, 0]);
  const i16 = decode(writeTri({ width: 2, height: 2, sampleCode: 2, step: 3, offset: -7,
    residuals: [[0], [-20000], [20000], [5]] }));
  assert.ok(i16.pixels instanceof Int16Array);
  assert.deepEqual([...i16.pixels], [-7, -32768, 32767, 8]);
  const f32 = decode(writeTri({ width: 2, height: 2, sampleCode: 3, step: 0.1, offset: 0.2,
    residuals: [[0], [1], [2], [3]] }));
  assert.ok(f32.pixels instanceof Float32Array);
  assert.deepEqual([...f32.pixels], [0.2, 0.2 + 0.1, 0.2 + 0.2, 0.2 + 0.1 * 3].map(Math.fround));
  const f64 = decode(writeTri({ width: 2, height: 2, sampleCode: 4, step: 0.1, offset: 0.2,
    residuals: [[0], [1], [2], [3]] }));
  assert.equal(f64.pixels[3], 0.2 + 0.1 * 3);
  const big = decode(writeTri({ width: 2, height: 2, sampleCode: 1, step: 2 ** 30, offset: -(2 ** 33),
    residuals: [[0], [4], [9], [8]] }));
  assert.deepEqual([...big.pixels], [0, 0, 65535, 0]);
  // YCoCg-R on samples near 2^62 (section 5: exact integers): Y = 2^31 + S a and
  // Cg = 2^31 + S b cancel to G = 14, which binary64 samples would lose
  const S = 2 ** 31 - 9, v = [-1073741726, 0, 2147483449];
  const ycc = decode(writeTri({ width: 2, height: 2, channels: 3, transform: 1, step: S,
    offset: 2 ** 31, residuals: [v, v, v, v] }));
  assert.deepEqual([...ycc.pixels.slice(0, 3)], [0, 14, 0]);
});

test('the image size limit comes before any allocation', () => {
  const bytes = writeTri({ width: 16384, height: 16384, levels: [] });
  const limit = (e) => e instanceof TriFormatError && e.rule === null && /limit/.test(e.message);
  assert.throws(() => decode(bytes), limit);
  assert.throws(() => decode(writeTri({ ...base, levels: [] }), { maxPixels: 100 }), limit);
});

test('decodeStream yields a picture whenever more can be drawn, the last one final', async () => {
  const random = rng(8);
  const levels = randomLevels(random, 20 * 14, 70, 3, [0, 19, 260, 279]);
  const bytes = writeTri({ width: 20, height: 14, levels,
    residuals: Array.from({ length: 74 }, () => [Math.round(random() * 255)]) });
  const pieces = [];
  for (let k = 0; k < bytes.length; k += 9) pieces.push(bytes.slice(k, k + 9));
  const stream = new ReadableStream({
    pull(controller) { if (pieces.length) controller.enqueue(pieces.shift()); else controller.close(); },
  });
  const pictures = [];
  for await (const picture of decodeStream(stream)) pictures.push(picture);
  assert.ok(pictures.length > 5);
  // more points each time (the last may repeat the one before, now checked by its CRC)
  for (let i = 1; i < pictures.length - 1; i++) assert.ok(pictures[i].points > pictures[i - 1].points);
  const last = pictures.at(-1);
  assert.equal(last.truncated, false);
  assert.deepEqual(last.pixels, decode(bytes).pixels);
  // a stream that stops early: the pictures end truncated; strict mode throws
  const short = () => new ReadableStream({ start(c) { c.enqueue(bytes.slice(0, bytes.length - 10)); c.close(); } });
  const got = [];
  for await (const picture of decodeStream(short())) got.push(picture);
  assert.equal(got.at(-1).truncated, true);
  await assert.rejects(async () => { for await (const _ of decodeStream(short(), { strict: true })) ; },
    (e) => e instanceof TriFormatError && e.rule === null);
});

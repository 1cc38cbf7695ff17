// A minimal .tri v4 writer for the tests, from format_spec/tri-format.md: the range
// encoder of section 4 and the container of sections 1-2. It codes the residuals it is
// given (not values), so a test controls every bit of a stream; it makes no pictures.
import { crc32 } from '../tri.js';

const BANK = 48 + (48 * 47) / 2;

export class RangeEncoder {
  constructor(banks) {
    this.models = new Uint16Array(banks * BANK).fill(2048);
    this.low = 0; this.range = 0xffffffff; this.cache = 0; this.cacheSize = 1;
    this.out = [];
  }

  shiftLow() {
    if (this.low < 0xff000000 || this.low >= 2 ** 32) {
      const carry = this.low >= 2 ** 32 ? 1 : 0;
      let temp = this.cache;
      for (let i = 0; i < this.cacheSize; i++) { this.out.push((temp + carry) & 0xff); temp = 0xff; }
      this.cacheSize = 0;
      this.cache = Math.floor(this.low / 2 ** 24) & 0xff;
    }
    this.cacheSize++;
    this.low = (this.low % 2 ** 24) * 256;
  }

  bit(m, b) {
    const p = this.models[m];
    const bound = (this.range >>> 12) * p;
    if (!b) { this.range = bound; this.models[m] = p + ((4096 - p) >> 5); }
    else { this.low += bound; this.range -= bound; this.models[m] = p - (p >> 5); }
    while (this.range < 2 ** 24) { this.range *= 256; this.shiftLow(); }
  }

  uint(bank, u) {
    const base = bank * BANK;
    const v = u + 1;
    let k = 0;
    while (2 ** (k + 1) <= v) k++;
    for (let i = 0; i < k; i++) this.bit(base + i, 1);
    if (k < 48) this.bit(base + k, 0);
    const mant = base + 48 + (k * (k - 1)) / 2;
    for (let j = k - 1; j >= 0; j--) this.bit(mant + j, Math.floor(v / 2 ** j) % 2);
  }

  /** The stream bytes; `trim` drops trailing zero bytes (at most 4), as encoders may. */
  finish(trim = false) {
    for (let i = 0; i < 5; i++) this.shiftLow();
    const out = this.out;
    for (let i = 0; trim && i < 4 && out.length && out[out.length - 1] === 0; i++) out.pop();
    return Uint8Array.from(out);
  }
}

export function varint(v) {
  const out = [];
  do {
    const low = v % 128;
    v = Math.floor(v / 128);
    out.push(low | (v > 0 ? 0x80 : 0));
  } while (v > 0);
  return out;
}

export const zigzag = (v) => (v >= 0 ? 2 * v : -2 * v - 1);

function u32(v) { return [(v >>> 24) & 255, (v >>> 16) & 255, (v >>> 8) & 255, v & 255]; }

function f64(v) {
  const b = new Uint8Array(8);
  new DataView(b.buffer).setFloat64(0, v, false);
  return [...b];
}

export function cornerCount(w, h) { return w >= 2 && h >= 2 ? 4 : w * h > 1 ? 2 : 1; }

/**
 * Build a file. `levels` lists each level's grid indices (ascending); `residuals` gives
 * the coded residual of every point (corners first) per channel (default 0). `header`
 * overrides raw header fields for the tests of bad headers; `stream` replaces the coded
 * stream bytes.
 */
export function writeTri({
  width, height, channels = 1, sampleCode = 0, transform = 0, metric = 0, grid = 1,
  step = 1, offset = 0, levels = [], residuals = null, chunks = [], trim = true,
  layoutExtra = 0, stream = null, levelPoints = null, streamLength = null,
}) {
  const nCorners = cornerCount(width, height);
  const nPoints = nCorners + levels.reduce((a, l) => a + l.length, 0);
  const res = (i, c) => (residuals ? (residuals[i] ?? [])[c] ?? 0 : 0);
  if (!stream) {
    const enc = new RangeEncoder(1 + channels);
    let i = 0;
    for (; i < nCorners; i++) for (let c = 0; c < channels; c++) enc.uint(1 + c, zigzag(res(i, c)));
    for (const level of levels) {
      let prev = -1;
      for (const g of level) {
        enc.uint(0, g - prev - 1);
        prev = g;
        for (let c = 0; c < channels; c++) enc.uint(1 + c, zigzag(res(i, c)));
        i++;
      }
    }
    stream = enc.finish(trim);
  }
  const isFloat = sampleCode >= 3;
  const layout = (channels - 1) | (sampleCode << 2) | (transform << 5) |
    ((chunks.length ? 1 : 0) << 6) | layoutExtra;
  const head = [0x89, 0x54, 0x52, 4, ...varint(width), ...varint(height), layout, metric,
    ...varint(grid)];
  if (isFloat) head.push(...f64(step), ...f64(offset));
  else head.push(...varint(step), ...varint(zigzag(offset)));
  const lp = levelPoints ?? levels.map((l) => l.length);
  head.push(...varint(lp.length));
  for (const n of lp) head.push(...varint(n));
  if (chunks.length) {
    head.push(...varint(chunks.length));
    for (const { type, data } of chunks) {
      head.push(...[...type].map((ch) => ch.charCodeAt(0)), ...varint(data.length));
      for (const b of data) head.push(b);
    }
  }
  head.push(...varint(streamLength ?? stream.length));
  const headBytes = Uint8Array.from(head);
  const out = new Uint8Array(headBytes.length + stream.length + 8);
  out.set(headBytes);
  out.set(u32(crc32(headBytes)), headBytes.length);
  out.set(stream, headBytes.length + 4);
  out.set(u32(crc32(stream)), out.length - 4);
  return out;
}

/** Recompute both CRCs of a file whose header ends at `streamStart`. */
export function fixCrcs(bytes, streamStart) {
  const b = Uint8Array.from(bytes);
  b.set(u32(crc32(b, 0, streamStart - 4)), streamStart - 4);
  b.set(u32(crc32(b, streamStart, b.length - 4)), b.length - 4);
  return b;
}

/** Deterministic pseudo-random numbers (mulberry32). */
export function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 2 ** 32;
  };
}

/** `count` distinct grid indices below `cells`, split into levels, each sorted. */
export function randomLevels(random, cells, count, nLevels, exclude = []) {
  const chosen = new Set();
  const skip = new Set(exclude);
  while (chosen.size < count) {
    const g = Math.floor(random() * cells);
    if (!skip.has(g)) chosen.add(g);
  }
  const all = [...chosen];
  const levels = Array.from({ length: nLevels }, () => []);
  all.forEach((g, i) => levels[i % nLevels].push(g));
  return levels.filter((l) => l.length).map((l) => l.sort((a, b) => a - b));
}

// tri.js: a decoder for the .tri triangulated-image format, version 5, written from
// format_spec/tri-format.md alone (section numbers below are the spec's). Plain ES module,
// no dependencies; runs in browsers and node.
//
//   decode(bytes, options)   -> picture {width, height, channels, sampleType, levels,
//                               pixels, truncated, chunks, points, levelsComplete}
//                               (options: maxPixels, strict; width and height, or scale:
//                               the mesh drawn at that size)
//   decodeMesh(bytes)        -> {points, values, triangles, ...}
//   new TriDecoder().push(b) -> a picture of every point available so far, or null
//   decodeStream(stream)     -> async generator of pictures
//
// Every bad input throws TriFormatError, whose `.rule` is the spec's rule name.
//
// Exactness: every value is a JS number holding an integer, and every formula is used
// only where its magnitudes stay below 2^53 (where that is not guaranteed by the format's
// bounds, a float estimate decides when it is certain and BigInt when it is not; the
// `stats` counters record how often).

/**
 * Bad input: `rule` names the broken rule of the spec, e.g. 'header-crc'; it is null,
 * as in the reference decoder, for a file that ends too soon to draw anything (or is
 * truncated in strict mode) and for an image over the decoder's pixel limit.
 */
export class TriFormatError extends Error {
  constructor(rule, message) {
    super(rule ? `[${rule}] ${message}` : message);
    this.name = 'TriFormatError';
    this.rule = rule;
  }
}

/** Pixels above which decoders refuse an image unless told otherwise (as the reference). */
export const MAX_PIXELS = 2 ** 27;

/** How often exact arithmetic needed BigInt (of all incircle tests, plane rows and
 * predictions, samples); for the benchmark. */
export const stats = { incircle: 0, incircleBig: 0, planeBig: 0, sampleBig: 0 };

export const SAMPLE_TYPES = ['u8', 'u16', 'i16', 'f32', 'f64'];
const ARRAYS = [Uint8Array, Uint16Array, Int16Array, Float32Array, Float64Array];
const INT_RANGE = [[0, 255], [0, 65535], [-32768, 32767]];
const F32_MAX = 3.4028234663852886e38;

const SIGNATURE = [0x89, 0x54, 0x52];
const VERSION = 5;
const OLD_VERSIONS = { 4: 4, 0x49: 3 };  // version 3's signature has 'I' in the fourth byte
const MAX_SIDE = 16384;
const MAX_TARGET_SIDE = 65536;      // a side of a picture drawn at another size
const MAX_LEVELS = 255;
const LEVEL_SHIFT = 0x0f, LEVEL_CORRECTIONS = 0x10, LEVEL_RESERVED = 0xe0;  // level_code bits
const MAX_SHIFT = 15;               // level_shift + channel_shift
const MAX_CHUNKS = 64;
const MAX_CHUNK_BYTES = 2 ** 24;    // the chunks together: types, length varints, payloads
const MAX_STREAM = 2 ** 32 - 1;
const SCAN_BLOCK = 32, SCAN_SPREAD = 8;  // scan blocks: B = 32, or less so that 8 B <= max side
const MAX_CODED = 2 ** 31;          // vertex values: |v| < 2^31
const MAX_UNARY = 46;               // uint(): k must stay below this
const BAD_UNARY = -1;               // uint()'s answer to a unary run of 46 ones
const BANK = 48 + (48 * 47) / 2;    // 48 unary models, then M[k][j], j < k < 48
const STARVED = Symbol('starved');  // a record needs stream bytes not yet received

// ---------------------------------------------------------------------------------------
// CRC-32 (ISO 3309), table driven.

const CRC_TABLE = (() => {
  const t = new Int32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    t[n] = c;
  }
  return t;
})();

export function crc32(bytes, start = 0, end = bytes.length) {
  let c = -1;
  for (let i = start; i < end; i++) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return (c ^ -1) >>> 0;
}

function readU32(b, pos) {
  return ((b[pos] << 24) | (b[pos + 1] << 16) | (b[pos + 2] << 8) | b[pos + 3]) >>> 0;
}

// ---------------------------------------------------------------------------------------
// Header (sections 1-2), parsed as its bytes arrive: a generator over the bytes received
// so far (`src.buf`, `src.n`) that yields whenever it needs more, so that every header
// byte is read once whatever the pieces (a chunk's payload is taken once it is whole).
// Only the checks that finding the CRC needs come before it (section 10, steps 1-2).

function* parseHeader(src, maxPixels) {
  let pos = 0;
  function* need(count) { while (src.n - pos < count) yield; }
  function* byte() { yield* need(1); return src.buf[pos++]; }
  function* varint(name) {  // LEB128, minimal, at most 5 bytes [varint]
    let value = 0;
    for (let i = 0; i < 5; i++) {
      const b = yield* byte();
      value += (b & 0x7f) * 2 ** (7 * i);
      if (!(b & 0x80)) {
        if (b === 0 && i > 0) throw new TriFormatError('varint', `${name}: varint not minimal`);
        return value;
      }
    }
    throw new TriFormatError('varint', `${name}: varint longer than 5 bytes`);
  }
  function* take(count) {  // a copy (of a Buffer too, whose slice is a view)
    yield* need(count);
    pos += count;
    return new Uint8Array(src.buf.subarray(pos - count, pos));
  }

  for (let i = 0; i < SIGNATURE.length; i++) {
    if ((yield* byte()) !== SIGNATURE[i]) throw new TriFormatError('signature', 'not a .tri file (bad signature)');
  }
  const version = yield* byte();
  if (version !== VERSION) {
    const old = OLD_VERSIONS[version];
    throw new TriFormatError('version', old
      ? `a version-${old} .tri file; this decoder reads version ${VERSION} (re-encode it with a current encoder)`
      : `unsupported version byte ${version} (this decoder reads version ${VERSION})`);
  }
  const h = { width: yield* varint('width'), height: yield* varint('height') };
  const layout = yield* byte();
  h.channels = (layout & 3) + 1;
  h.sampleCode = (layout >> 2) & 7;
  h.transform = (layout >> 5) & 1;
  h.hasChunks = (layout >> 6) & 1;
  h.hasParams = (layout >> 7) & 1;
  // the sample type says how step and offset are stored: an unknown one stops parsing
  if (h.sampleCode > 4) throw new TriFormatError('header-range', `layout byte 0x${layout.toString(16)}: sample type ${h.sampleCode} unknown`);
  h.isFloat = h.sampleCode >= 3;
  const nLevels = yield* varint('n_levels');
  if (nLevels > MAX_LEVELS) throw new TriFormatError('header-range', `n_levels ${nLevels} (at most ${MAX_LEVELS})`);
  h.levelPoints = [];
  h.levelCodes = [0];  // level 0, the corners: shift 0, no corrections
  for (let k = 1; k <= nLevels; k++) {
    h.levelPoints.push(yield* varint(`level_points[${k}]`));
    h.levelCodes.push(yield* byte());
  }
  h.metric = null;  // not recorded without params
  h.grid = 1; h.step = 1; h.offset = 0;
  h.channelShift = new Array(h.channels).fill(0);
  h.channelLevels = new Array(h.channels).fill(nLevels);
  if (h.hasParams) {
    h.metric = yield* byte();
    h.grid = yield* varint('grid');
    if (h.isFloat) {
      const raw = yield* take(16);
      const view = new DataView(raw.buffer);
      h.step = view.getFloat64(0, false);
      h.offset = view.getFloat64(8, false);
    } else {
      h.step = yield* varint('step');
      const z = yield* varint('offset');
      h.offset = unzigzag(z);
    }
    for (let c = 1; c < h.channels; c++) {
      h.channelShift[c] = yield* byte();
      h.channelLevels[c] = yield* varint(`channel_levels[${c}]`);
    }
  }
  h.chunks = [];
  if (h.hasChunks) {
    const count = yield* varint('chunk count');
    if (count < 1 || count > MAX_CHUNKS) throw new TriFormatError('chunk', `${count} chunks (1..${MAX_CHUNKS} when has_chunks is set)`);
    const start = pos;
    for (let e = 0; e < count; e++) {
      const type = String.fromCharCode(...(yield* take(4)));
      const length = yield* varint(`chunk ${type} length`);
      if (pos - start + length > MAX_CHUNK_BYTES) {
        throw new TriFormatError('chunk', `chunk ${JSON.stringify(type)} of ${length} bytes brings the chunks past ${MAX_CHUNK_BYTES} bytes`);
      }
      h.chunks.push({ type, data: yield* take(length) });
    }
  }
  h.streamLength = yield* varint('stream_length');
  const crcPos = pos;
  yield* need(4);
  if (crc32(src.buf, 0, crcPos) !== readU32(src.buf, crcPos)) {
    throw new TriFormatError('header-crc', 'header CRC mismatch (the header is damaged)');
  }
  h.streamStart = crcPos + 4;
  checkHeader(h, maxPixels);
  return h;
}

/** The CRC-checked header's rules (section 10, step 4), in that order; then the limit. */
function checkHeader(h, maxPixels) {
  const range = (ok, what) => { if (!ok) throw new TriFormatError('header-range', what); };
  const L = h.levelPoints.length;
  range(h.width >= 1 && h.width <= MAX_SIDE && h.height >= 1 && h.height <= MAX_SIDE,
    `image size ${h.width}x${h.height} (sides 1..${MAX_SIDE})`);
  range(!h.transform || (h.channels === 3 && !h.isFloat),
    'the YCoCg-R transform needs 3 channels of an integer sample type');
  range(h.levelPoints.every((n) => n >= 1), 'a level of 0 points');
  range(h.levelCodes.every((code) => !(code & LEVEL_RESERVED)), 'a level code with a bit 5-7 set');
  range(h.metric === null || h.metric <= 11, `metric ${h.metric} (0..11)`);
  range(h.grid >= 1 && h.grid <= MAX_SIDE, `grid ${h.grid} (1..${MAX_SIDE})`);
  range(h.isFloat || h.step >= 1, 'step 0');
  range(h.channelLevels.every((n) => n <= L), `channel levels ${h.channelLevels.slice(1)} (0..${L})`);
  h.levelShift = h.levelCodes.map((code) => code & LEVEL_SHIFT);
  h.corrections = h.levelCodes.map((code) => !!(code & LEVEL_CORRECTIONS));
  range(Math.max(...h.levelShift) + Math.max(...h.channelShift) <= MAX_SHIFT,
    `value shifts ${h.levelShift.slice(1)} + ${h.channelShift.slice(1)} above ${MAX_SHIFT}`);
  range(h.streamLength <= MAX_STREAM, `stream_length ${h.streamLength} (below 2^32)`);
  h.corners = cornerList(h.width, h.height);
  h.gridW = Math.ceil(h.width / h.grid);
  h.gridH = Math.ceil(h.height / h.grid);
  h.cells = h.gridW * h.gridH;
  h.nPoints = h.corners.length + h.levelPoints.reduce((a, b) => a + b, 0);
  if (h.nPoints > h.width * h.height || h.nPoints > h.corners.length + h.cells) {
    throw new TriFormatError('too-many-points', `${h.nPoints} points in a ${h.width}x${h.height} image with grid ${h.grid}`);
  }
  if (h.isFloat) {
    const top = h.sampleCode === 3 ? F32_MAX : Number.MAX_VALUE;
    const ok = Number.isFinite(h.step) && h.step > 0 && Number.isFinite(h.offset) &&
      Math.abs(h.offset) + h.step * 2 ** 31 <= top;
    if (!ok) throw new TriFormatError('value-overflow', `step ${h.step}, offset ${h.offset} overflow ${SAMPLE_TYPES[h.sampleCode]}`);
  } else if (BigInt(Math.abs(h.offset)) + BigInt(h.step) * 2n ** 31n > 2n ** 62n) {
    throw new TriFormatError('value-overflow', `step ${h.step}, offset ${h.offset}: samples exceed 2^62`);
  }
  for (const { type } of h.chunks) {
    if (!/^[A-Za-z]{4}$/.test(type)) {
      throw new TriFormatError('chunk', `chunk type ${JSON.stringify(type)} is not four ASCII letters`);
    }
    if (type.charCodeAt(0) < 97 && type !== VOID_CHUNK) throw new TriFormatError('chunk', `unknown critical chunk ${type}`);
  }
  if (h.width * h.height > maxPixels) {
    throw new TriFormatError(null, `image of ${h.width}x${h.height} pixels exceeds the decoder's limit of ${maxPixels} (option maxPixels)`);
  }
  h.voids = readVoids(h);
  h.sampleType = SAMPLE_TYPES[h.sampleCode];
  h.levels = L + 1;
  // unit exponents u(k, c) = 2^(level_shift[k] + channel_shift[c]); coded[k][c]
  h.units = h.levelShift.map((s) => h.channelShift.map((t) => 2 ** (s + t)));
  h.coded = h.levelShift.map((_, k) => h.channelLevels.map((n) => k <= n));
  h.levelEnds = [h.corners.length];  // points decoded at the end of each level
  for (const n of h.levelPoints) h.levelEnds.push(h.levelEnds[h.levelEnds.length - 1] + n);
}

// ---------------------------------------------------------------------------------------
// The VOID chunk (format_spec/ancillary-chunks.md section 4): the samples that hold no
// data and the value they decode to. Its rules, all [voids], come right after the header's.

const VOID_CHUNK = 'VOID';
const VOID_HEAD = 9;                // value (binary64) and planes
const VOID_MIN_BYTES = 10;          // the head and a one-byte pair count
const VOID_ZEROS = 1, VOID_ONES = 2;  // the runs' model banks Z and O
const QUIET_NAN_HIGH = 0x7ff80000;  // the one NaN a chunk may hold: 0x7FF8000000000000

/** The voids of header h: {value, planes, mask} (mask: planes * height rows of width
 * bytes, 1 = void), or null without a VOID chunk. */
function readVoids(h) {
  const found = h.chunks.filter((c) => c.type === VOID_CHUNK);
  if (!found.length) return null;
  const bad = (what) => { throw new TriFormatError('voids', what); };
  if (found.length > 1) bad('more than one VOID chunk');
  const data = found[0].data;
  if (data.length < VOID_MIN_BYTES) bad(`VOID chunk of ${data.length} bytes (at least ${VOID_MIN_BYTES})`);
  const head = new DataView(data.buffer, data.byteOffset, data.length);
  const value = head.getFloat64(0, false);
  if (Number.isNaN(value)) {
    if (head.getUint32(0, false) !== QUIET_NAN_HIGH || head.getUint32(4, false) !== 0) {
      bad('VOID value is a NaN other than 0x7FF8000000000000');
    }
    if (!h.isFloat) bad(`VOID value NaN for ${SAMPLE_TYPES[h.sampleCode]} samples`);
  } else if (h.isFloat) {
    if (h.sampleCode === 3 && Math.fround(value) !== value) bad(`VOID value ${value} is not an f32 number`);
  } else {
    const [lo, hi] = INT_RANGE[h.sampleCode];
    if (!(Number.isInteger(value) && value >= lo && value <= hi)) {
      bad(`VOID value ${value} is not a ${SAMPLE_TYPES[h.sampleCode]} integer`);
    }
  }
  const planes = data[8];
  if (planes !== 1 && planes !== h.channels) bad(`VOID chunk of ${planes} planes for ${h.channels} channels`);
  let pairs = 0, pos = VOID_HEAD;
  for (let i = 0; ; i++) {  // LEB128, minimal, at most 5 bytes
    if (i === 5 || pos >= data.length) bad('VOID pair count a bad varint');
    const b = data[pos++];
    pairs += (b & 0x7f) * 2 ** (7 * i);
    if (!(b & 0x80)) {
      if (b === 0 && i > 0) bad('VOID pair count a bad varint');
      break;
    }
  }
  const S = planes * h.width * h.height;
  if (pairs < 1 || pairs > Math.floor((S + 1) / 2)) bad(`${pairs} VOID runs of 1s in ${S} samples`);
  const runs = data.subarray(pos), T = runs.length;
  // a range decoder of the core with banks 1 and 2 of its own for Z and O
  const d = new StreamDecoder({ channels: 1, streamLength: T, streamStart: 0 });
  d.bytes = runs; d.avail = T; d.whole = true; d.logging = false;
  const coded = new Uint8Array(S);
  let at = 0;
  try {
    for (let i = 0; i < 5; i++) d.code = ((d.code << 8) | d.nextByte()) >>> 0;
    for (let k = 0; k < pairs; k++) {
      const zeros = d.uint(VOID_ZEROS), ones = d.uint(VOID_ONES);
      if (zeros === BAD_UNARY || ones === BAD_UNARY) bad('VOID runs too long to code');
      at += zeros + (k > 0 ? 1 : 0);
      const end = at + ones + 1;
      if (end > S) bad(`VOID runs cover more than the ${S} samples`);
      coded.fill(1, at, end);
      at = end;
    }
  } catch (e) {
    if (e instanceof TriFormatError && e.rule === 'stream-length') bad(`VOID runs read past their ${T} bytes`);
    throw e;
  }
  if (d.P < T) bad(`VOID runs take ${d.P} bytes of a stream of ${T}`);
  const W = h.width;
  for (let i = W; i < S; i++) coded[i] ^= coded[i - W];  // each row XOR the void row above
  return { value, planes, mask: coded };
}

/** Set the void samples of a picture drawn at TW x TH to the void value: each pixel takes
 * the mask of the coded pixel under its centre (NaN stores as the type's quiet NaN). */
function applyVoids(h, voids, pixels, TW, TH) {
  const W = h.width, H = h.height, C = h.channels, { value, planes, mask } = voids;
  const cols = new Int32Array(TW);
  for (let X = 0; X < TW; X++) cols[X] = Math.floor(((2 * X + 1) * W) / (2 * TW));
  for (let Y = 0; Y < TH; Y++) {
    const y = Math.floor(((2 * Y + 1) * H) / (2 * TH));
    for (let X = 0; X < TW; X++) {
      const o = (Y * TW + X) * C;
      if (planes === 1) {
        if (mask[y * W + cols[X]]) for (let c = 0; c < C; c++) pixels[o + c] = value;
      } else {
        for (let c = 0; c < C; c++) if (mask[(c * H + y) * W + cols[X]]) pixels[o + c] = value;
      }
    }
  }
}

function cornerList(w, h) {
  const out = [];
  for (const [x, y] of [[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]]) {
    if (!out.some(([a, b]) => a === x && b === y)) out.push([x, y]);
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Scan order (section 3): blocks of B x B cells in bit-reversed Morton order, raster
// order inside a block. Memory follows the blocks (8 bytes for B^2 cells), not the cells.

class Scan {
  constructor(wg, hg) {
    let B = SCAN_BLOCK;
    while (B > 1 && SCAN_SPREAD * B > Math.max(wg, hg)) B /= 2;
    const bw = Math.ceil(wg / B), bh = Math.ceil(hg / B);
    let m = 0;
    while (2 ** m < Math.max(bw, bh)) m++;
    const n = bw * bh;
    this.wg = wg;
    this.x0 = new Uint16Array(n); this.y0 = new Uint16Array(n);  // cells: below 2^14
    this.B = B; this.starts = new Uint32Array(n);                // ranks: below 2^28
    let i = 0, start = 0;
    for (let key = 0; key < 4 ** m; key++) {
      let z = 0;  // the Morton code whose 2m bits reversed are the key
      for (let b = 0; b < 2 * m; b++) z |= ((key >> b) & 1) << (2 * m - 1 - b);
      let bx = 0, by = 0;
      for (let j = 0; j < m; j++) { bx |= ((z >> (2 * j)) & 1) << j; by |= ((z >> (2 * j + 1)) & 1) << j; }
      if (bx >= bw || by >= bh) continue;
      this.x0[i] = bx * B; this.y0[i] = by * B;
      this.starts[i] = start;
      start += Math.min(B, wg - bx * B) * Math.min(B, hg - by * B);
      i++;
    }
  }

  /** The cell (gx, gy) of rank r (below the cell count), into out[0], out[1]. */
  cell(r, out) {
    const starts = this.starts;
    let lo = 0, hi = starts.length - 1;  // the last block starting at or before r
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (starts[mid] <= r) lo = mid; else hi = mid - 1;
    }
    const offset = r - starts[lo], w = Math.min(this.B, this.wg - this.x0[lo]);
    out[0] = this.x0[lo] + (offset % w);
    out[1] = this.y0[lo] + Math.floor(offset / w);
  }
}

// ---------------------------------------------------------------------------------------
// Exact predicates (section 8).

function orient(ax, ay, bx, by, cx, cy) {
  return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);  // |terms| < 2^29: exact
}

/** Sign of the incircle determinant, exact. */
function incircleSign(ax, ay, bx, by, cx, cy, dx, dy) {
  stats.incircle++;
  const adx = ax - dx, ady = ay - dy, bdx = bx - dx, bdy = by - dy, cdx = cx - dx, cdy = cy - dy;
  const al = adx * adx + ady * ady, bl = bdx * bdx + bdy * bdy, cl = cdx * cdx + cdy * cdy;
  // Each factor below is exact (|coordinates| < 2^14: lifts < 2^29, inner terms < 2^44);
  // only the three products and two sums round, each by at most 2^-53 relative.
  const t1 = adx * (bdy * cl - cdy * bl);
  const t2 = ady * (bdx * cl - cdx * bl);
  const t3 = al * (bdx * cdy - cdx * bdy);
  const det = t1 - t2 + t3;
  const perm = Math.abs(t1) + Math.abs(t2) + Math.abs(t3);
  if (perm <= 2 ** 53) return Math.sign(det);  // every term and partial sum exact
  if (Math.abs(det) > perm * 2 ** -50) return Math.sign(det);  // error < 3 * 2^-53 * perm
  stats.incircleBig++;
  const B = BigInt;
  const d = B(adx) * (B(bdy) * B(cl) - B(cdy) * B(bl)) - B(ady) * (B(bdx) * B(cl) - B(cdx) * B(bl)) +
    B(al) * (B(bdx * cdy - cdx * bdy));
  return d > 0n ? 1 : d < 0n ? -1 : 0;
}

function later(ax, ay, bx, by) {  // raster order: is a after b?
  return ay > by || (ay === by && ax > bx);
}

/** Is d inside the circle of the positive triangle abc, ties by symbolic perturbation? */
function inCircle(ax, ay, bx, by, cx, cy, dx, dy) {
  const s = incircleSign(ax, ay, bx, by, cx, cy, dx, dy);
  if (s !== 0) return s > 0;
  let mx = ax, my = ay, m = 0;
  if (later(bx, by, mx, my)) { mx = bx; my = by; m = 1; }
  if (later(cx, cy, mx, my)) { mx = cx; my = cy; m = 2; }
  if (later(dx, dy, mx, my)) m = 3;
  if (m === 0) return orient(bx, by, cx, cy, dx, dy) > 0;
  if (m === 1) return orient(cx, cy, ax, ay, dx, dy) > 0;
  if (m === 2) return orient(ax, ay, bx, by, dx, dy) > 0;
  return false;
}

/** floor(n / d) for integers, d > 0, |n| < 2^53. */
function floorDiv(n, d) {
  let q = Math.floor(n / d);
  const r = n - q * d;
  if (r < 0) q--; else if (r >= d) q++;
  return q;
}

/**
 * The plane value floor((2 (z0 w0 + z1 w1 + z2 w2) + D) / (2 D)) of section 9, as the
 * quotient q and remainder r over den = 2D: q and r into qr[0] and qr[1], q returned.
 * `zmax` bounds |z|; the weights are those of a point in the closed triangle (w >= 0,
 * sum D), so the numerator is below (2 zmax + 1) D.
 */
function planeValue(z0, z1, z2, w0, w1, w2, D, zmax, qr) {
  const den = 2 * D;
  if ((2 * zmax + 1) * D < 2 ** 53) {
    const num = 2 * (z0 * w0 + z1 * w1 + z2 * w2) + D;
    const q = floorDiv(num, den);
    qr[0] = q;
    qr[1] = num - q * den;
    return q;
  }
  stats.planeBig++;
  const B = BigInt;
  const num = 2n * (B(z0) * B(w0) + B(z1) * B(w1) + B(z2) * B(w2)) + B(D);
  const bd = B(den);
  let q = num / bd;
  let r = num - q * bd;
  if (r < 0n) { q -= 1n; r += bd; }
  qr[0] = Number(q);
  qr[1] = Number(r);
  return qr[0];
}

// ---------------------------------------------------------------------------------------
// Points: positions and coded values, growing as they are decoded (never sized from the
// header, which may lie).

class Points {
  constructor(channels) {
    this.C = channels;
    this.n = 0;
    this.x = new Int32Array(64);
    this.y = new Int32Array(64);
    this.v = new Int32Array(64 * channels);
  }

  push(x, y, vals) {
    if (this.n === this.x.length) {
      const grow = (a, k) => { const b = new Int32Array(a.length * 2); b.set(a); return b; };
      this.x = grow(this.x); this.y = grow(this.y); this.v = grow(this.v);
    }
    const i = this.n++;
    this.x[i] = x; this.y[i] = y;
    for (let c = 0; c < this.C; c++) this.v[i * this.C + c] = vals[c];
    return i;
  }
}

// ---------------------------------------------------------------------------------------
// Triangulation (section 8): incremental insertion with Lawson flips on half-edges.
// Triangle t owns half-edges 3t, 3t+1, 3t+2; tri[e] is the start vertex of e, which runs
// to tri[next(e)]; half[e] is the twin or -1 on the image border. orient > 0 throughout.

const next3 = (e) => (e % 3 === 2 ? e - 2 : e + 1);
const prev3 = (e) => (e % 3 === 0 ? e + 2 : e - 1);

// Walks start from a triangle remembered for the point's 16x16-pixel cell (any triangle
// is a correct start; a near one makes the walk short whatever the insertion order).
const CELL_SHIFT = 4;

class Mesh {
  constructor(pts, width, height, cap = 64) {
    this.qr = new Float64Array(2);  // planeValue's quotient and remainder
    this.pts = pts;
    this.tri = new Int32Array(3 * cap);
    this.half = new Int32Array(3 * cap);
    this.nTri = 0;
    this.hint = 0;
    this.stack = new Int32Array(64);
    this.cellsW = ((width - 1) >> CELL_SHIFT) + 1;
    this.cells = width ? new Int32Array(this.cellsW * (((height - 1) >> CELL_SHIFT) + 1)) : null;
  }

  static ofCorners(pts, width, height) {  // corners 0..3 = (0,0), (w-1,0), (0,h-1), (w-1,h-1)
    const m = new Mesh(pts, width, height);
    m.nTri = 2;
    m.set(0, 0, 1, 2, -1, 5, -1);
    m.set(1, 1, 3, 2, -1, -1, 1);
    m.stack[0] = 1;
    m.legalize(1);  // the rectangle's corners are cocircular: the tie rule picks the diagonal
    return m;
  }

  clone() {
    const m = new Mesh(this.pts, 0, 0, 1);
    m.tri = this.tri.slice();
    m.half = this.half.slice();
    m.cellsW = this.cellsW;
    m.cells = this.cells.slice();
    m.nTri = this.nTri;
    m.hint = this.hint;
    return m;
  }

  link(e, f) {
    this.half[e] = f;
    if (f >= 0) this.half[f] = e;
  }

  set(t, a, b, c, ha, hb, hc) {
    const tri = this.tri;
    tri[3 * t] = a; tri[3 * t + 1] = b; tri[3 * t + 2] = c;
    this.link(3 * t, ha); this.link(3 * t + 1, hb); this.link(3 * t + 2, hc);
  }

  reserve(extra) {
    if (3 * (this.nTri + extra) <= this.tri.length) return;
    const grow = (a) => { const b = new Int32Array(a.length * 2); b.set(a); return b; };
    this.tri = grow(this.tri);
    this.half = grow(this.half);
  }

  /** Remember a triangle for the cells of every triangle's centroid and corners: walks
   * then start near their point, whatever order the points come in (a level's spread
   * order jumps across the image from one point to the next). */
  index() {
    const tri = this.tri, px = this.pts.x, py = this.pts.y, cells = this.cells, cw = this.cellsW;
    for (let t = 0; t < this.nTri; t++) {
      const a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
      cells[(py[a] >> CELL_SHIFT) * cw + (px[a] >> CELL_SHIFT)] = t + 1;
      cells[(py[b] >> CELL_SHIFT) * cw + (px[b] >> CELL_SHIFT)] = t + 1;
      cells[(py[c] >> CELL_SHIFT) * cw + (px[c] >> CELL_SHIFT)] = t + 1;
      const x = Math.floor((px[a] + px[b] + px[c]) / 3), y = Math.floor((py[a] + py[b] + py[c]) / 3);
      cells[(y >> CELL_SHIFT) * cw + (x >> CELL_SHIFT)] = t + 1;
    }
  }

  /** A triangle containing (x, y) (closed), walking from the hint. */
  locate(x, y) {
    const tri = this.tri, half = this.half, px = this.pts.x, py = this.pts.y;
    const cell = (y >> CELL_SHIFT) * this.cellsW + (x >> CELL_SHIFT);
    let t = this.cells[cell] - 1;  // stored + 1: 0 is "none yet"
    if (t < 0) t = this.hint < this.nTri ? this.hint : 0;
    let from = -1;  // the half-edge we entered through: never test it again
    for (let steps = 0; steps < 4 * this.nTri + 16; steps++) {
      let moved = false;
      for (let i = 0; i < 3; i++) {
        const e = 3 * t + i;
        if (e === from) continue;
        const a = tri[e], b = tri[i === 2 ? e - 2 : e + 1];
        const ax = px[a], ay = py[a];
        if ((px[b] - ax) * (y - ay) - (py[b] - ay) * (x - ax) < 0) {
          const f = half[e];
          if (f < 0) return -1;  // outside the image: cannot happen for grid points
          from = f;
          t = (f / 3) | 0;
          moved = true;
          break;
        }
      }
      if (!moved) { this.hint = t; this.cells[cell] = t + 1; return t; }
    }
    // a visibility walk terminates in a Delaunay triangulation; a plain scan, just in case
    for (t = 0; t < this.nTri; t++) {
      let inside = true;
      for (let i = 0; i < 3 && inside; i++) {
        const a = tri[3 * t + i], b = tri[3 * t + (i + 1) % 3];
        inside = orient(px[a], py[a], px[b], py[b], x, y) >= 0;
      }
      if (inside) { this.hint = t; return t; }
    }
    return -1;
  }

  /** Write the plane values at (x, y) into out; false if (x, y) is already a vertex. */
  predict(x, y, out) {
    const t = this.locate(x, y);
    const tri = this.tri, px = this.pts.x, py = this.pts.y, pv = this.pts.v, C = this.pts.C;
    const a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
    if ((px[a] === x && py[a] === y) || (px[b] === x && py[b] === y) || (px[c] === x && py[c] === y)) {
      return false;
    }
    const D = orient(px[a], py[a], px[b], py[b], px[c], py[c]);
    const w0 = orient(px[b], py[b], px[c], py[c], x, y);
    const w1 = orient(px[c], py[c], px[a], py[a], x, y);
    const w2 = D - w0 - w1;
    for (let k = 0; k < C; k++) {
      const z0 = pv[a * C + k], z1 = pv[b * C + k], z2 = pv[c * C + k];
      const zmax = Math.max(Math.abs(z0), Math.abs(z1), Math.abs(z2));
      out[k] = planeValue(z0, z1, z2, w0, w1, w2, D, zmax, this.qr);
    }
    return true;
  }

  /** Insert point p (not a vertex yet, inside the rectangle). */
  insert(p) {
    const px = this.pts.x, py = this.pts.y;
    const x = px[p], y = py[p];
    const t = this.locate(x, y);
    const tri = this.tri;
    let onEdge = -1;
    for (let i = 0; i < 3; i++) {
      const a = tri[3 * t + i], b = tri[3 * t + (i + 1) % 3];
      if (orient(px[a], py[a], px[b], py[b], x, y) === 0) onEdge = 3 * t + i;
    }
    this.reserve(3);
    const half = this.half;
    if (onEdge < 0) {
      const a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
      const hab = half[3 * t], hbc = half[3 * t + 1], hca = half[3 * t + 2];
      const t1 = this.nTri, t2 = this.nTri + 1;
      this.nTri += 2;
      this.set(t, a, b, p, hab, 3 * t1 + 2, 3 * t2 + 1);
      this.set(t1, b, c, p, hbc, 3 * t2 + 2, 3 * t + 1);
      this.set(t2, c, a, p, hca, 3 * t + 2, 3 * t1 + 1);
      this.push3(3 * t, 3 * t1, 3 * t2, -1);
    } else {
      const e = onEdge, f = half[e];
      const a = tri[e], b = tri[next3(e)], c = tri[prev3(e)];
      const hbc = half[next3(e)], hca = half[prev3(e)];
      const t2 = this.nTri++;
      if (f < 0) {
        this.set(t, p, b, c, -1, hbc, 3 * t2 + 1);
        this.set(t2, a, p, c, -1, 3 * t + 2, hca);
        this.push3(3 * t + 1, 3 * t2 + 2, -1, -1);
      } else {
        const u = (f / 3) | 0;
        const d = tri[prev3(f)];
        const had = half[next3(f)], hdb = half[prev3(f)];
        const u2 = this.nTri++;
        this.set(t, p, b, c, 3 * u2, hbc, 3 * t2 + 1);
        this.set(t2, a, p, c, 3 * u, 3 * t + 2, hca);
        this.set(u, p, a, d, 3 * t2, had, 3 * u2 + 1);
        this.set(u2, b, p, d, 3 * t, 3 * u + 2, hdb);
        this.push3(3 * t + 1, 3 * t2 + 2, 3 * u + 1, 3 * u2 + 2);
      }
    }
    this.hint = t;
  }

  push3(a, b, c, d) {
    const s = this.stack;
    let n = 0;
    s[n++] = a;
    s[n++] = b;
    if (c >= 0) s[n++] = c;
    if (d >= 0) s[n++] = d;
    this.legalize(n);
  }

  /** Lawson flips from the stacked half-edges, each opposite the new point. */
  legalize(n) {
    const tri = this.tri, half = this.half, px = this.pts.x, py = this.pts.y;
    while (n > 0) {
      const e = this.stack[--n];
      const f = half[e];
      if (f < 0) continue;
      const en = next3(e), ep = prev3(e), fn = next3(f), fp = prev3(f);
      const a = tri[e], b = tri[en], p = tri[ep], d = tri[fp];
      if (!inCircle(px[a], py[a], px[b], py[b], px[p], py[p], px[d], py[d])) continue;
      // quad a, d, b, p: the diagonal a-b becomes p-d; t = (d, p, a), u = (p, d, b)
      const hpa = half[ep], hbp = half[en], had = half[fn], hdb = half[fp];
      tri[e] = d; tri[en] = p; tri[ep] = a;
      tri[f] = p; tri[fn] = d; tri[fp] = b;
      this.link(e, f); this.link(en, hpa); this.link(ep, had);
      this.link(fn, hdb); this.link(fp, hbp);
      if (n + 2 > this.stack.length) {
        const s = new Int32Array(this.stack.length * 2); s.set(this.stack); this.stack = s;
      }
      this.stack[n++] = ep;
      this.stack[n++] = fn;
    }
  }

  triangles() {
    return new Uint32Array(this.tri.buffer.slice(0, 12 * this.nTri));
  }

  /**
   * Draw the picture of coded size W x H at TW x TH (`view`), band by band: output rows
   * [y0, y0 + rows) into `drawing.out` (row y0 first, channels interleaved), then
   * `done(y0, rows)`, for y0 = 0, rows, 2 rows... A triangle is set up once for each band
   * it crosses, found through a list of the triangles by first band.
   */
  draw(drawing, view, rows, done) {
    const tri = this.tri, px = this.pts.x, py = this.pts.y, pv = this.pts.v, C = this.pts.C;
    const { H, TH } = view, coded = view.W === view.TW && H === TH;
    const nTri = this.nTri, nBands = Math.ceil(TH / rows);
    if (nBands === 1 && coded) {  // the whole picture at once (8-bit samples): no lists
      for (let t = 0; t < nTri; t++) {
        const a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
        drawTriangle(drawing, view.W, H, C, 0, TH, px[a], py[a], px[b], py[b], px[c], py[c], pv, a * C, b * C, c * C);
      }
      done(0, TH);
      return;
    }
    const first = new Int32Array(nBands + 1);  // triangles by first band, counting sort
    const top = new Int32Array(nTri), bottom = new Int32Array(nTri);  // their output rows
    for (let t = 0; t < nTri; t++) {
      const a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
      top[t] = firstRowAt(Math.min(py[a], py[b], py[c]), H, TH);
      bottom[t] = lastRowAt(Math.max(py[a], py[b], py[c]), H, TH);
      first[Math.min(nBands - 1, (top[t] / rows) | 0) + 1]++;
    }
    for (let k = 0; k < nBands; k++) first[k + 1] += first[k];
    const byBand = new Int32Array(nTri), fill = first.slice(0, nBands);
    for (let t = 0; t < nTri; t++) byBand[fill[Math.min(nBands - 1, (top[t] / rows) | 0)]++] = t;
    const active = new Int32Array(nTri);
    let nActive = 0;
    for (let k = 0; k < nBands; k++) {
      const y0 = k * rows, y1 = Math.min(TH, y0 + rows);
      let kept = 0;
      for (let i = 0; i < nActive; i++) if (bottom[active[i]] >= y0) active[kept++] = active[i];
      nActive = kept;
      for (let i = first[k]; i < first[k + 1]; i++) active[nActive++] = byBand[i];
      for (let i = 0; i < nActive; i++) {
        const t = active[i], a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
        if (coded) drawTriangle(drawing, view.W, H, C, y0, y1, px[a], py[a], px[b], py[b], px[c], py[c], pv, a * C, b * C, c * C);
        else drawTriangleAt(drawing, view, C, y0, y1, px[a], py[a], px[b], py[b], px[c], py[c], pv, a * C, b * C, c * C);
      }
      done(y0, y1 - y0);
    }
  }
}

// ---------------------------------------------------------------------------------------
// Drawing at a target size TW x TH (section 9). Output pixel (X, Y) samples the mesh at
// p = (nx / dx, ny / dy), dx = 2 TW, dy = 2 TH, nx = clamp((2X + 1) W - TW, 0, (W-1) dx).

/** nx of output column X (or ny of row Y, given H and TH). */
function sampleAt(X, W, TW) {
  const n = (2 * X + 1) * W - TW;
  return n < 0 ? 0 : Math.min(n, (W - 1) * 2 * TW);
}

/** The first output row whose sample lies at or below coded row y. */
function firstRowAt(y, H, TH) {
  return y <= 0 ? 0 : Math.ceil((2 * TH * y + TH - H) / (2 * H));
}

/** The last output row whose sample lies at or above coded row y. */
function lastRowAt(y, H, TH) {
  return y >= H - 1 ? TH - 1 : Math.floor((2 * TH * y + TH - H) / (2 * H));
}

// Ownership (section 9) row by row. For an edge u -> v that is not horizontal, the test
// "o > 0, or o = 0 and the tie key is positive" bounds row y's pixels by the crossing
// x + rem/m of the edge's line (0 <= rem < m = |dy|):
//   dy < 0 (inner side right of the crossing): lo = x if exact and x != W-1, else x+1
//   dy > 0 (inner side left):                  hi = x-1 if exact and x != W-1, else x
// with "exact" meaning rem = 0. A horizontal edge only decides its own row (all or
// nothing there): in if (dx > 0) == (it is not the last row). Of the three half-planes
// a row needs only the edges that span it: one bounds lo, one hi; where a side has two
// edges they meet at the middle vertex, on whose row both give the same bound. Each
// edge is walked down from its upper end, where its crossing is exact, by integer steps.

// A triangle's sides (`Drawing.sides`): lo edges at 0 and 4, hi edges at 8 and 12, in row
// order; per edge: x and y of its upper end, the per-row step of its crossing (whole
// part), then srem * 65536 + m.

/** Record edge u -> v (not horizontal) on its side in `sides`; returns the side's new
 * count. */
function addEdge(sides, base, count, ux, uy, vx, vy) {
  const dy = vy - uy, m = Math.abs(dy), s = dy > 0 ? vx - ux : ux - vx;
  const step = floorDiv(s, m);
  const top = dy > 0 ? 0 : 1;  // which end is upper
  let k = base + 4 * count;
  const ey = top === 0 ? uy : vy;
  if (count === 1 && ey < sides[base + 1]) {
    for (let i = 0; i < 4; i++) sides[base + 4 + i] = sides[base + i];
    k = base;
  }
  sides[k] = top === 0 ? ux : vx;
  sides[k + 1] = ey;
  sides[k + 2] = step;
  sides[k + 3] = (s - step * m) * 65536 + m;  // srem < m <= 16383: both fit, exactly
  return count + 1;
}

// Samples in a band of rows drawn as coded values (4 MB): the working set of drawing,
// beyond the picture itself. At least a line of 16384 pixels of 4 channels.
const BAND_SAMPLES = 2 ** 20;

/**
 * One draw of a picture: where its samples go and the scratch space of its triangles.
 * `out` receives mul * value + add for each sample: (1, 0) for coded values, (step,
 * offset) when 8-bit samples are written straight into the picture (a
 * Uint8ClampedArray, whose stores clip); `plain`, for those 8-bit samples, is a plain
 * Uint8Array view of the picture, whose stores skip the clamping, for the triangles
 * whose samples all lie in 0..255 (else null).
 */
class Drawing {
  constructor(out, mul = 1, add = 0, plain = null) {
    this.out = out;
    this.mul = mul;
    this.add = add;
    this.plain = plain;
    this.coef = new Float64Array(5 * 4);  // per channel: a, b, k (numerator a x + b y + k), dq, dr
    this.sides = new Float64Array(16);  // the coded size's edges (addEdge)
    this.edges = new Float64Array(16);  // a target size's edges (sideEdge)
    this.plane = new Float64Array(9 * 4);  // a target size's planes (planeAt)
    this.qr = new Float64Array(2);  // planeValue's and planeAt's quotient and remainder
  }
}

/** The rows of triangle (x0, y0), (x1, y1), (x2, y2) within rows [r0, r1), into
 * `drawing`'s picture from row r0 on. */
function drawTriangle(drawing, W, H, C, r0, r1, x0, y0, x1, y1, x2, y2, pv, i0, i1, i2) {
  const { out, mul, add, coef, sides } = drawing;
  const ytop = Math.min(y0, y1, y2), ybot = Math.max(y0, y1, y2);
  const yfrom = Math.max(ytop, r0), yto = Math.min(ybot, r1 - 1);
  if (yfrom > yto) return;
  const D = orient(x0, y0, x1, y1, x2, y2);
  const den = 2 * D;
  const lastRow = H - 1, lastCol = W - 1;
  let skipTop = false, skipBot = false, nLo = 0, nHi = 0;
  // edges v0->v1, v1->v2, v2->v0
  for (let e = 0; e < 3; e++) {
    const ux = e === 0 ? x0 : e === 1 ? x1 : x2, uy = e === 0 ? y0 : e === 1 ? y1 : y2;
    const vx = e === 0 ? x1 : e === 1 ? x2 : x0, vy = e === 0 ? y1 : e === 1 ? y2 : y0;
    if (vy === uy) {  // a horizontal edge lies on the top or bottom row: is it excluded?
      const excluded = (vx - ux > 0) !== (uy < lastRow);
      if (uy === ytop) skipTop = excluded; else skipBot = excluded;
    } else if (vy < uy) nLo = addEdge(sides, 0, nLo, ux, uy, vx, vy);
    else nHi = addEdge(sides, 8, nHi, ux, uy, vx, vy);
  }
  let zmax = 0, zlo = Infinity, zhi = -Infinity;
  for (let c = 0; c < C; c++) {
    const z0 = pv[i0 + c], z1 = pv[i1 + c], z2 = pv[i2 + c];
    zmax = Math.max(zmax, Math.abs(z0), Math.abs(z1), Math.abs(z2));
    zlo = Math.min(zlo, z0, z1, z2);
    zhi = Math.max(zhi, z0, z1, z2);
    // (no leading negation: -2 * 0 would be -0, which makes V8 drop its integer code)
    const a = 2 * (z0 * (y1 - y2) + z1 * (y2 - y0) + z2 * (y0 - y1));
    const b = 2 * (z0 * (x2 - x1) + z1 * (x0 - x2) + z2 * (x1 - x0));
    const w0 = x1 * (y2 - y1) - y1 * (x2 - x1), w1 = x2 * (y0 - y2) - y2 * (x0 - x2);
    const dq = floorDiv(a, den);
    coef[5 * c] = a; coef[5 * c + 1] = b;
    coef[5 * c + 2] = 2 * (z0 * w0 + z1 * w1 + z2 * (D - w0 - w1)) + D;
    coef[5 * c + 3] = dq; coef[5 * c + 4] = a - dq * den;
  }
  // |a x|, |b y|, |k| < 2^33 zmax: the linear form is exact in binary64 below zmax = 2^20
  const linear = zmax < 2 ** 20;
  // samples within int32 (then mul (dq + 1) is exact in binary64, |dq| < 2^16 zmax, and
  // wraps to int32 exactly, as every step below does)
  const intSteps = mul === Math.floor(mul) && add === Math.floor(add) &&
    (2 * zmax + 2) * Math.abs(mul) + Math.abs(add) < 2 ** 31;
  // the plane values lie between the vertices' (floor(P + 1/2) of a mean of integers)
  const plain = drawing.plain !== null && zlo * mul + add >= 0 && zhi * mul + add <= 255 ? drawing.plain : null;
  const S = sides;
  // the current lo and hi edges: crossing lx + lr / lm, per-row step lst + lsr / lm,
  // started at row yfrom (or at the second edge's upper end)
  const loSwitch = nLo === 2 ? S[5] : -1, hiSwitch = nHi === 2 ? S[13] : -1;
  let k = loSwitch >= 0 && yfrom >= loSwitch ? 4 : 0;
  let lst = S[k + 2], lsr = Math.floor(S[k + 3] / 65536), lm = S[k + 3] % 65536;
  let d = yfrom - S[k + 1];  // rows below the edge's upper end: d lsr < 2^28
  let lx = S[k] + d * lst + Math.floor((d * lsr) / lm), lr = (d * lsr) % lm;
  k = hiSwitch >= 0 && yfrom >= hiSwitch ? 12 : 8;
  let hst = S[k + 2], hsr = Math.floor(S[k + 3] / 65536), hm = S[k + 3] % 65536;
  d = yfrom - S[k + 1];
  let hx = S[k] + d * hst + Math.floor((d * hsr) / hm), hr = (d * hsr) % hm;
  for (let y = yfrom; y <= yto; y++) {
    if (y === loSwitch) { lx = S[4]; lr = 0; lst = S[6]; lsr = Math.floor(S[7] / 65536); lm = S[7] % 65536; }
    if (y === hiSwitch) { hx = S[12]; hr = 0; hst = S[14]; hsr = Math.floor(S[15] / 65536); hm = S[15] % 65536; }
    // branch-free, as the pixel steps below (exactness and carries are coin tosses)
    let lo = lx + 1 - ((lr === 0) & (lx !== lastCol));
    let hi = hx - ((hr === 0) & (hx !== lastCol));
    lx += lst; lr += lsr;
    const lc = (lm - 1 - lr) >> 31;  // -1: carry
    lx -= lc; lr -= lm & lc;
    hx += hst; hr += hsr;
    const hc = (hm - 1 - hr) >> 31;
    hx -= hc; hr -= hm & hc;
    if (lo < 0) lo = 0;
    if (hi > lastCol) hi = lastCol;
    if (lo > hi || (y === ytop && skipTop) || (y === ybot && skipBot)) continue;
    const rowBase = (y - r0) * W * C;
    for (let c = 0; c < C; c++) {
      let q, r;
      if (linear) {
        const num = coef[5 * c] * lo + coef[5 * c + 1] * y + coef[5 * c + 2];
        q = Math.floor(num / den);
        r = num - q * den;
        if (r < 0) { q--; r += den; } else if (r >= den) { q++; r -= den; }
      } else {
        const w0 = orient(x1, y1, x2, y2, lo, y), w1 = orient(x2, y2, x0, y0, lo, y);
        q = planeValue(pv[i0 + c], pv[i1 + c], pv[i2 + c], w0, w1, D - w0 - w1, D, zmax, drawing.qr);
        r = drawing.qr[1];
      }
      // Stepping in int32 (r + dr < 2 den < 2^30), branch-free (the carry is a coin
      // toss for the CPU's predictor): t = r + dr - den, no carry when t < 0 (b = -1).
      // The stored sample s = mul q + add is stepped itself when it fits in int32 (the
      // samples of the triangle lie between its vertices'); a wrapping step past the
      // row's end does no harm.
      r |= 0;
      const dn = den | 0, drn = (coef[5 * c + 4] - den) | 0;
      const end = rowBase + hi * C + c;
      if (intSteps) {
        let v = (q * mul + add) | 0;
        const vstep = (coef[5 * c + 3] + 1) * mul | 0, m = mul | 0;
        if (plain !== null) {  // the same steps, a store site of its own array type
          for (let i = rowBase + lo * C + c; i <= end; i += C) {
            plain[i] = v;
            const t = (r + drn) | 0;
            const b = t >> 31;
            v = (v + vstep - (m & b)) | 0;
            r = (t + (dn & b)) | 0;
          }
          continue;
        }
        for (let i = rowBase + lo * C + c; i <= end; i += C) {
          out[i] = v;
          const t = (r + drn) | 0;
          const b = t >> 31;
          v = (v + vstep - (m & b)) | 0;
          r = (t + (dn & b)) | 0;
        }
      } else {
        q |= 0;
        const dq1 = (coef[5 * c + 3] + 1) | 0;
        for (let i = rowBase + lo * C + c; i <= end; i += C) {
          out[i] = q * mul + add;
          const t = (r + drn) | 0;
          const b = t >> 31;
          q = (q + dq1 + b) | 0;
          r = (t + (dn & b)) | 0;
        }
      }
    }
  }
}

// Edges of a triangle at a target size (`Drawing.edges`), by side (lo at 0 and 4, hi at 8
// and 12, in row order): the upper end's x and y, then the lower end's minus the upper
// end's.

function sideEdge(edges, base, count, ax, ay, bx, by) {  // a the upper end
  let k = base + 4 * count;
  if (count === 1 && ay < edges[base + 1]) {
    for (let i = 0; i < 4; i++) edges[base + 4 + i] = edges[base + i];
    k = base;
  }
  edges[k] = ax; edges[k + 1] = ay; edges[k + 2] = bx - ax; edges[k + 3] = by - ay;
  return count + 1;
}

/**
 * The edge at edges[k] crosses sample row ny at nx = c + f, 0 <= f < 1 (in units of
 * 1/dx). Returns the bound of the row's inner samples it gives (section 9's ownership):
 * for a lo edge (inside right of it) c if f == 0 and c != lastNx, else c + 1; for a hi
 * edge (inside left of it) c - 1 if f == 0 and c != lastNx, else c. Every product stays
 * below 2^49.
 */
function crossing(edges, k, ny, dx, dy, lastNx, hiEdge) {
  const den = edges[k + 3] * dy;                    // < 2^31
  const num = edges[k + 2] * (ny - edges[k + 1] * dy);  // < 2^45
  const q = floorDiv(num, den), g = dx * (num - q * den);  // < 2^48
  const q2 = floorDiv(g, den);
  const c = dx * (edges[k] + q) + q2;
  return (g === q2 * den && c !== lastNx ? c : c + 1) - hiEdge;
}

// Per channel at a target size (`Drawing.plane`): A, B, N0 (the plane's numerator N =
// A (x - x0) + B (y - y0) + N0), qa, ra, qb, rb (A = qa dx + ra, B = qb dy + rb), and the
// step of the value along a row, dV + dR / (2 D dx) a sample.

/**
 * The value at sample (nx / dx, ny / dy) of channel c's plane, floor(T / 2D) by the floor
 * split of section 9, into qr[0], with qr[1] the remainder of floor(dx N(p)) over 2 D dx
 * (what stepping along the row needs). Binary64 when zmax < 2^19 (every term below 2^53),
 * BigInt otherwise.
 */
function planeAt(plane, qr, c, nx, ny, dx, dy, x0, y0, D, small) {
  const k = 9 * c;
  const xi = Math.floor(nx / dx), fx = nx - xi * dx, yi = Math.floor(ny / dy), fy = ny - yi * dy;
  const qa = plane[k + 3], ra = plane[k + 4], qb = plane[k + 5], rb = plane[k + 6];
  if (small) {
    const I = plane[k] * (xi - x0) + plane[k + 1] * (yi - y0) + plane[k + 2] + qa * fx + qb * fy;
    const ax = ra * fx, by = rb * fy;
    const fa = Math.floor(ax / dx), fb = Math.floor(by / dy);
    const carry = (ax - fa * dx) * dy + (by - fb * dy) * dx >= dx * dy ? 1 : 0;
    const v = floorDiv(I + fa + fb + carry, 2 * D);
    qr[0] = v;
    qr[1] = dx * (I - 2 * D * v) + ax + Math.floor((dx * by) / dy);
    return;
  }
  stats.planeBig++;
  const B = BigInt, bdx = B(dx), bdy = B(dy);
  const N0 = (2n * B(plane[k + 2]) + 1n) * B(D);  // plane[k + 2] holds z0 here
  const I = B(plane[k]) * B(xi - x0) + B(plane[k + 1]) * B(yi - y0) + N0 + B(qa) * B(fx) + B(qb) * B(fy);
  const ax = B(ra) * B(fx), by = B(rb) * B(fy);
  const fa = ax / bdx, fb = by / bdy;  // non-negative: truncation is floor
  const carry = (ax - fa * bdx) * bdy + (by - fb * bdy) * bdx >= bdx * bdy ? 1n : 0n;
  const T = I + fa + fb + carry, d2 = 2n * B(D);
  let v = T / d2;
  if (v * d2 > T) v -= 1n;
  qr[0] = Number(v);
  qr[1] = Number(bdx * (I - d2 * v) + ax + (bdx * by) / bdy);
}

/** Triangle (x0, y0), (x1, y1), (x2, y2) drawn at the view's target size, output rows
 * [r0, r1) into `drawing`'s picture from row r0 on. */
function drawTriangleAt(drawing, view, C, r0, r1, x0, y0, x1, y1, x2, y2, pv, i0, i1, i2) {
  const { out, mul, add, edges, plane, qr } = drawing;
  const { W, H, TW, TH } = view, dx = 2 * TW, dy = 2 * TH;
  const ytop = Math.min(y0, y1, y2), ybot = Math.max(y0, y1, y2);
  const yfrom = Math.max(firstRowAt(ytop, H, TH), r0), yto = Math.min(lastRowAt(ybot, H, TH), r1 - 1);
  if (yfrom > yto) return;
  const D = orient(x0, y0, x1, y1, x2, y2);
  const lastNx = (W - 1) * dx;
  let skipTop = false, skipBot = false, nLo = 0, nHi = 0;
  for (let e = 0; e < 3; e++) {
    const ux = e === 0 ? x0 : e === 1 ? x1 : x2, uy = e === 0 ? y0 : e === 1 ? y1 : y2;
    const vx = e === 0 ? x1 : e === 1 ? x2 : x0, vy = e === 0 ? y1 : e === 1 ? y2 : y0;
    if (vy === uy) {  // on the top or bottom row: in or out there, all of it
      const excluded = (vx - ux > 0) !== (uy < H - 1);
      if (uy === ytop) skipTop = excluded; else skipBot = excluded;
    } else if (vy < uy) nLo = sideEdge(edges, 0, nLo, vx, vy, ux, uy);
    else nHi = sideEdge(edges, 8, nHi, ux, uy, vx, vy);
  }
  let zmax = 0;
  for (let c = 0; c < C; c++) {
    const z0 = pv[i0 + c], z1 = pv[i1 + c], z2 = pv[i2 + c];
    zmax = Math.max(zmax, Math.abs(z0), Math.abs(z1), Math.abs(z2));
  }
  const small = zmax < 2 ** 19;
  const den = 2 * D * dx;  // < 2^47
  for (let c = 0; c < C; c++) {
    const z0 = pv[i0 + c], z1 = pv[i1 + c], z2 = pv[i2 + c], k = 9 * c;
    const A = 2 * (z0 * (y1 - y2) + z1 * (y2 - y0) + z2 * (y0 - y1));  // < 2^47: exact
    const Bc = 2 * (z0 * (x2 - x1) + z1 * (x0 - x2) + z2 * (x1 - x0));
    plane[k] = A; plane[k + 1] = Bc;
    // N at v0, (2 z0 + 1) D, is below 2^49 when small; else planeAt rebuilds it from z0
    plane[k + 2] = small ? (2 * z0 + 1) * D : z0;
    plane[k + 3] = floorDiv(A, dx); plane[k + 4] = A - plane[k + 3] * dx;
    plane[k + 5] = floorDiv(Bc, dy); plane[k + 6] = Bc - plane[k + 5] * dy;
    if (small) {  // per sample A 2W / (2 D dx), A 2W below 2^50
      plane[k + 7] = floorDiv(A * 2 * W, den); plane[k + 8] = A * 2 * W - plane[k + 7] * den;
    } else {
      const step = BigInt(A) * BigInt(2 * W), bden = BigInt(den);
      let q = step / bden;
      if (q * bden > step) q -= 1n;
      plane[k + 7] = Number(q); plane[k + 8] = Number(step - q * bden);
    }
  }
  // the output columns whose samples are not clamped: nx from 0 up to (W - 1) dx
  const firstX = Math.max(0, Math.ceil((TW - W) / (2 * W)));
  const lastX = Math.min(TW - 1, Math.floor((lastNx + TW - W) / (2 * W)));
  for (let Y = yfrom; Y <= yto; Y++) {
    const ny = sampleAt(Y, H, TH);
    if ((skipTop && ny === ytop * dy) || (skipBot && ny === ybot * dy)) continue;
    // the lo and hi edges of this row: the first of a side's two above its middle vertex
    const lk = nLo === 2 && ny >= edges[5] * dy ? 4 : 0, hk = nHi === 2 && ny >= edges[13] * dy ? 12 : 8;
    const nxLo = crossing(edges, lk, ny, dx, dy, lastNx, 0);
    const nxHi = crossing(edges, hk, ny, dx, dy, lastNx, 1);
    const lo = nxLo <= 0 ? 0 : Math.max(0, Math.ceil((nxLo - W + TW) / (2 * W)));
    const hi = nxHi >= lastNx ? TW - 1 : Math.min(TW - 1, Math.floor((nxHi - W + TW) / (2 * W)));
    if (lo > hi) continue;
    const rowBase = (Y - r0) * TW * C;
    for (let ch = 0; ch < C; ch++) {
      const k = 9 * ch, dV = plane[k + 7], dR = plane[k + 8];
      let X = lo, i = rowBase + lo * C + ch;
      if (X < firstX) {  // samples clamped to the left border: one value
        planeAt(plane, qr, ch, 0, ny, dx, dy, x0, y0, D, small);
        const v = qr[0] * mul + add;
        for (const end = Math.min(hi, firstX - 1); X <= end; X++, i += C) out[i] = v;
      }
      const end = Math.min(hi, lastX);
      if (X <= end) {
        planeAt(plane, qr, ch, sampleAt(X, W, TW), ny, dx, dy, x0, y0, D, small);
        let v = qr[0], r = qr[1];
        for (; X <= end; X++, i += C) {
          out[i] = v * mul + add;
          v += dV; r += dR;
          if (r >= den) { r -= den; v++; }
        }
      }
      if (X <= hi) {  // samples clamped to the right border
        planeAt(plane, qr, ch, lastNx, ny, dx, dy, x0, y0, D, small);
        const v = qr[0] * mul + add;
        for (; X <= hi; X++, i += C) out[i] = v;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// One-row and one-column images: vertices sorted along the line, joined by segments.

class Line {
  constructor(pts, axis) {
    this.pts = pts;
    this.axis = axis;           // 0: positions are x (one row), 1: y (one column)
    this.order = new Int32Array(16);  // point indices sorted by position
    this.n = 0;
  }

  clone() {
    const l = new Line(this.pts, this.axis);
    l.order = this.order.slice();
    l.n = this.n;
    return l;
  }

  pos(i) { return this.axis ? this.pts.y[i] : this.pts.x[i]; }

  /** First slot whose position is >= s. */
  search(s) {
    let lo = 0, hi = this.n;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (this.pos(this.order[mid]) < s) lo = mid + 1; else hi = mid;
    }
    return lo;
  }

  insert(p) {
    const j = this.search(this.pos(p));
    if (this.n === this.order.length) {
      const o = new Int32Array(this.order.length * 2); o.set(this.order); this.order = o;
    }
    this.order.copyWithin(j + 1, j, this.n);
    this.order[j] = p;
    this.n++;
  }

  predict(x, y, out) {
    const s = this.axis ? y : x;
    const j = this.search(s);
    const C = this.pts.C, pv = this.pts.v;
    if (j < this.n && this.pos(this.order[j]) === s) return false;
    // the corners are the ends, so 0 < j < n
    const ia = this.order[j - 1], ib = this.order[j];
    const a = this.pos(ia), b = this.pos(ib);
    for (let c = 0; c < C; c++) out[c] = lineAt(pv[ia * C + c], pv[ib * C + c], a, b, s, 1);
    return true;
  }

  /** The picture at the view's size: the values along the line once (a sample per
   * output column, or row, of a column image), then every output row band by band. */
  draw(drawing, view, rows, done) {
    const { out, mul, add } = drawing;
    const C = this.pts.C, pv = this.pts.v, order = this.order, axis = this.axis;
    const { TW, TH } = view, side = axis ? view.H : view.W, n = axis ? TH : TW, d = 2 * n;
    const line = new Float64Array(n * C);
    for (let t = 0, j = 0; t < n; t++) {
      const at = sampleAt(t, side, n);  // position at / d along the line
      if (this.n === 1) {
        for (let c = 0; c < C; c++) line[t * C + c] = pv[order[0] * C + c];
        continue;
      }
      while (j + 2 < this.n && this.pos(order[j + 1]) * d < at) j++;
      const ia = order[j], ib = order[j + 1], a = this.pos(ia), b = this.pos(ib);
      for (let c = 0; c < C; c++) line[t * C + c] = lineAt(pv[ia * C + c], pv[ib * C + c], a, b, at, d);
    }
    for (let y0 = 0; y0 < TH; y0 += rows) {
      const y1 = Math.min(TH, y0 + rows);
      for (let Y = y0, i = 0; Y < y1; Y++) {
        for (let X = 0; X < TW; X++) {
          const k = (axis ? Y : X) * C;
          for (let c = 0; c < C; c++) out[i++] = line[k + c] * mul + add;
        }
      }
      done(y0, y1 - y0);
    }
  }

  triangles() { return new Uint32Array(0); }
}

/** The value at position at / d between line vertices a <= at / d <= b with values za,
 * zb: floor(P + 1/2) by section 9's integer form (every term below 2^48). */
function lineAt(za, zb, a, b, at, d) {
  const xi = Math.floor(at / d), f = at - xi * d, dz2 = 2 * (zb - za);
  const q = floorDiv(dz2, d), r = dz2 - q * d;
  return za + floorDiv(dz2 * (xi - a) + q * f + Math.floor((r * f) / d) + (b - a), 2 * (b - a));
}

// ---------------------------------------------------------------------------------------
// Sample values (section 5).

/** The samples of `count` pixels of coded values, into out[at..] (a new array if none). */
function toSamples(h, coded, count, out = new ARRAYS[h.sampleCode](count * h.channels), at = 0) {
  const n = count * h.channels;
  const { step, offset } = h;
  if (h.isFloat) {  // binary64 product, then sum: JS has no fused multiply-add
    for (let i = 0; i < n; i++) out[at + i] = offset + step * coded[i];
    return out;
  }
  const [lo, hi] = INT_RANGE[h.sampleCode];
  const clip = (s) => (s < lo ? lo : s > hi ? hi : s);
  // |offset| + step 2^31 <= 2^50: every sample and the transform's sums below 2^53
  const small = Math.abs(offset) + step * 2 ** 31 <= 2 ** 50;
  if (!small) stats.sampleBig += n;
  if (!h.transform) {
    if (small) {
      if (step === 1 && offset === 0) for (let i = 0; i < n; i++) out[at + i] = clip(coded[i]);
      else for (let i = 0; i < n; i++) out[at + i] = clip(offset + step * coded[i]);
    } else {
      const bs = BigInt(step), bo = BigInt(offset), blo = BigInt(lo), bhi = BigInt(hi);
      for (let i = 0; i < n; i++) {
        const s = bo + bs * BigInt(coded[i]);
        out[at + i] = Number(s < blo ? blo : s > bhi ? bhi : s);
      }
    }
    return out;
  }
  for (let i = 0; i < n; i += 3) {
    if (small) {
      const Y = offset + step * coded[i], Co = offset + step * coded[i + 1];
      const Cg = offset + step * coded[i + 2];
      const t = Y - Math.floor(Cg / 2), G = Cg + t, B = t - Math.floor(Co / 2);
      out[at + i] = clip(B + Co); out[at + i + 1] = clip(G); out[at + i + 2] = clip(B);
    } else {
      const bs = BigInt(step), bo = BigInt(offset);
      const Y = bo + bs * BigInt(coded[i]), Co = bo + bs * BigInt(coded[i + 1]);
      const Cg = bo + bs * BigInt(coded[i + 2]);
      const t = Y - (Cg >> 1n), G = Cg + t, B = t - (Co >> 1n);
      const big = (s) => Number(s < BigInt(lo) ? BigInt(lo) : s > BigInt(hi) ? BigInt(hi) : s);
      out[at + i] = big(B + Co); out[at + i + 1] = big(G); out[at + i + 2] = big(B);
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// The stream (sections 4 and 6): the range decoder and the level syntax, point by point.

class StreamDecoder {
  constructor(h) {
    this.h = h;
    const C = h.channels;
    this.models = new Uint16Array((1 + 2 * C) * BANK).fill(2048);
    this.pts = new Points(C);
    this.bytes = null;   // the file's bytes received so far
    this.base = h.streamStart;
    this.avail = 0;      // A: stream bytes received
    this.whole = false;  // every stream byte is here: bytes past T read as 0
    this.code = 0; this.range = 0xffffffff; this.P = 0; this.started = false;
    this.level = 0;      // the level being decoded: its points, then its corrections
    this.rank = -1;      // rank of the level's last point
    this.correcting = false;
    this.corrected = 0;  // vertices corrected so far by the current level
    this.records = 0;    // records decoded: corners, points, corrections
    this.scan = null;
    this.log = new Int32Array(2 * 1024); this.nLog = 0;  // model changes of the current record
    this.tokens = new Float64Array(1 + C);
    this.vals = new Float64Array(C); this.cell = new Int32Array(2);
    this.mesh = null;    // the points of the levels joined so far
    this.joined = 0;
    this.view = null;    // mesh plus the available points of the current level
    this.done = false;
  }

  nextByte() {
    const P = this.P;
    if (P < this.avail) { this.P = P + 1; return this.bytes[this.base + P]; }
    if (!this.whole) throw STARVED;
    if (P >= this.h.streamLength + 4) {  // P > A = T + 4 at the record's end: not available
      throw new TriFormatError('stream-length', `the stream ends before its last record (read ${P} of ${this.h.streamLength} bytes)`);
    }
    this.P = P + 1;
    return 0;
  }

  bit(m) {
    const models = this.models;
    const p = models[m];
    if (this.logging) { this.log[this.nLog++] = m; this.log[this.nLog++] = p; }
    const bound = (this.range >>> 12) * p;
    let b;
    if (this.code < bound) {
      this.range = bound;
      models[m] = p + ((4096 - p) >> 5);
      b = 0;
    } else {
      this.code -= bound;
      this.range -= bound;
      models[m] = p - (p >> 5);
      b = 1;
    }
    while (this.range < 16777216) {
      this.range *= 256;
      this.code = ((this.code << 8) | this.nextByte()) >>> 0;
    }
    return b;
  }

  /** An integer from bank `bank`, or BAD_UNARY at a unary run of 46 ones. */
  uint(bank) {
    const base = bank * BANK;
    let k = 0;
    while (this.bit(base + k)) if (++k >= MAX_UNARY) return BAD_UNARY;
    let v = 1;
    const mant = base + 48 + (k * (k - 1)) / 2;
    for (let j = k - 1; j >= 0; j--) v = 2 * v + this.bit(mant + j);
    return v - 1;
  }

  /** Tokens of one record from `banks[i]` for each i with use[i], into this.tokens;
   * returns how many were decoded (fewer when one is BAD_UNARY: the record ends there). */
  tokensOf(first, bankBase, use) {
    const t = this.tokens;
    let n = 0;
    if (first >= 0) { t[n] = this.uint(first); if (t[n++] === BAD_UNARY) return n; }
    for (let c = 0; c < use.length; c++) {
      if (!use[c]) continue;
      t[n] = this.uint(bankBase + c);
      if (t[n++] === BAD_UNARY) return n;
    }
    return n;
  }

  /** Decode every record available among the `received` bytes of the file. */
  advance(bytes, received, complete) {
    const h = this.h;
    this.bytes = bytes;
    this.avail = Math.max(0, Math.min(received - this.base, h.streamLength));
    this.whole = complete;
    this.logging = !complete;
    while (this.level < h.levels) {
      const code = this.code, range = this.range, P = this.P, started = this.started;
      this.nLog = 0;
      try {
        if (!this.started) {
          for (let i = 0; i < 5; i++) this.code = ((this.code << 8) | this.nextByte()) >>> 0;
          this.started = true;
        }
        if (this.correcting) this.correction(); else this.point();
      } catch (e) {
        if (e !== STARVED) throw e;
        this.code = code; this.range = range; this.P = P; this.started = started;
        for (let i = this.nLog - 2; i >= 0; i -= 2) this.models[this.log[i]] = this.log[i + 1];
        break;
      }
    }
    if (this.level === h.levels && complete && !this.done) {
      this.done = true;
      const T = h.streamLength;
      if (this.P < T) {
        throw new TriFormatError('stream-length', `the last record ends at byte ${this.P} of a ${T}-byte stream`);
      }
    }
  }

  /** A corner's or a point's record (section 4); its rules once it is whole (section 10). */
  point() {
    const h = this.h, C = h.channels, k = this.level, pts = this.pts, vals = this.vals, t = this.tokens;
    const corner = k === 0;
    const coded = h.coded[k], units = h.units[k];
    const n = this.tokensOf(corner ? -1 : 0, 1, coded);
    let x, y, rank = this.rank, i = 0;
    if (corner) {
      [x, y] = h.corners[pts.n];
      for (let c = 0; c < C; c++) vals[c] = pts.n ? pts.v[(pts.n - 1) * C + c] : 0;  // the previous corner's
    } else {
      if (t[i++] === BAD_UNARY) throw new TriFormatError('value-range', `level ${k}: a gap of 46 bits or more`);
      rank += t[0] + 1;
      if (rank >= h.cells) {
        throw new TriFormatError('position', `level ${k}: rank ${rank} beyond the ${h.cells} grid points`);
      }
      if (!this.scan) this.scan = new Scan(h.gridW, h.gridH);
      this.scan.cell(rank, this.cell);
      x = h.grid * this.cell[0];
      y = h.grid * this.cell[1];
      if (!this.mesh.predict(x, y, vals)) {
        throw new TriFormatError('position', `level ${k}: (${x}, ${y}) is already a vertex`);
      }
    }
    for (let c = 0; c < C; c++) {
      if (!coded[c]) continue;
      if (i >= n || t[i] === BAD_UNARY) throw new TriFormatError('value-range', `level ${k}: a value of 46 bits or more`);
      vals[c] += units[c] * unzigzag(t[i++]);  // exact: a power of two times an integer
      if (!(Math.abs(vals[c]) < MAX_CODED)) {
        throw new TriFormatError('value-range', `value ${vals[c]} at (${x}, ${y}) (|v| < 2^31)`);
      }
    }
    pts.push(x, y, vals);
    this.records++;
    this.rank = rank;
    if (pts.n === h.levelEnds[k]) this.join();
  }

  /** The level's points are all in: they join the mesh; then its corrections, if any. */
  join() {
    const h = this.h, end = this.pts.n;
    if (this.level === 0) {
      this.mesh = h.width >= 2 && h.height >= 2 ? Mesh.ofCorners(this.pts, h.width, h.height)
        : new Line(this.pts, h.width === 1 ? 1 : 0);
      if (!(this.mesh instanceof Mesh)) for (let i = 0; i < end; i++) this.mesh.insert(i);
    } else {
      const m = this.view || this.mesh;
      for (let i = this.view ? this.viewCount : this.joined; i < end; i++) m.insert(i);
      this.mesh = m;
      this.view = null;
      if (m instanceof Mesh) m.index();  // for the next level's predictions and insertions
    }
    this.joined = end;
    this.rank = -1;
    if (this.h.corrections[this.level]) {
      this.correcting = true;
      this.corrected = 0;
    } else {
      this.level++;
    }
  }

  /** A correction record of the current level: vertex `corrected` of the levels before. */
  correction() {
    const h = this.h, C = h.channels, k = this.level, t = this.tokens, v = this.pts.v;
    const coded = h.coded[k], units = h.units[k];
    const n = this.tokensOf(-1, 1 + C, coded);
    const j = this.corrected, vals = this.vals;
    for (let c = 0, i = 0; c < C; c++) {
      vals[c] = v[j * C + c];
      if (!coded[c]) continue;
      if (i >= n || t[i] === BAD_UNARY) throw new TriFormatError('value-range', `level ${k}: a correction of 46 bits or more`);
      vals[c] += units[c] * unzigzag(t[i++]);
      if (!(Math.abs(vals[c]) < MAX_CODED)) {
        throw new TriFormatError('value-range', `level ${k}: corrected value ${vals[c]} (|v| < 2^31)`);
      }
    }
    for (let c = 0; c < C; c++) v[j * C + c] = vals[c];
    this.records++;
    if (++this.corrected === h.levelEnds[k - 1]) {
      this.correcting = false;
      this.level++;
    }
  }

  /** The mesh of every point decoded so far (inserting the current level's into a copy). */
  current() {
    if (!this.mesh) return null;
    if (this.pts.n === this.joined) return this.mesh;
    if (!this.view) { this.view = this.mesh.clone(); this.viewCount = this.joined; }
    for (; this.viewCount < this.pts.n; this.viewCount++) this.view.insert(this.viewCount);
    return this.view;
  }
}

function unzigzag(u) {
  return u % 2 === 0 ? u / 2 : -(u + 1) / 2;
}

// ---------------------------------------------------------------------------------------
// Public API.

/** A caller's size option: {width, height} (whole pixels, 1..65536 each), {scale} (a
 * positive number) or neither; throws RangeError otherwise. */
function checkSize({ width, height, scale } = {}) {
  if (scale !== undefined && (width !== undefined || height !== undefined)) {
    throw new RangeError('give a scale or a width and height, not both');
  }
  if (scale !== undefined) {
    if (typeof scale !== 'number' || !Number.isFinite(scale) || scale <= 0) {
      throw new RangeError(`scale must be a positive number, not ${scale}`);
    }
    return { scale };
  }
  if (width === undefined && height === undefined) return {};
  for (const [name, v] of [['width', width], ['height', height]]) {
    if (!Number.isInteger(v) || v < 1 || v > MAX_TARGET_SIDE) {
      throw new RangeError(`${name} must be a whole number of pixels, 1..${MAX_TARGET_SIDE}, not ${v}`);
    }
  }
  return { width, height };
}

/** The drawing view of header h at a size option: {W, H, TW, TH}; the target must be
 * within 1..65536 a side and maxPixels in all (a decoder limit: no rule). */
function viewOf(h, size, maxPixels) {
  let TW = size.width ?? h.width, TH = size.height ?? h.height;
  if (size.scale !== undefined) {  // floor(s W + 1/2), s W rounded to binary64
    const half = (t) => { const f = Math.floor(t); return Math.max(1, t - f >= 0.5 ? f + 1 : f); };
    TW = half(size.scale * h.width);
    TH = half(size.scale * h.height);
    if (TW > MAX_TARGET_SIDE || TH > MAX_TARGET_SIDE) {
      throw new RangeError(`scale ${size.scale} gives ${TW}x${TH}, over ${MAX_TARGET_SIDE} a side`);
    }
  }
  if (TW * TH > maxPixels) {
    throw new TriFormatError(null, `a picture of ${TW}x${TH} pixels exceeds the decoder's limit of ${maxPixels} (option maxPixels)`);
  }
  return { W: h.width, H: h.height, TW, TH };
}

/**
 * Streaming decoder: `push` the file's bytes as they arrive; each push returns the
 * picture of every record (point, correction) available then, or null when nothing new
 * can be drawn. The push that completes the file (stream CRC checked) always returns the
 * final picture, `truncated: false` (the previous one's pixels, if its bytes brought no
 * new record).
 */
export class TriDecoder {
  constructor({ maxPixels = MAX_PIXELS, width, height, scale } = {}) {
    this.maxPixels = maxPixels;
    this.size = checkSize({ width, height, scale });  // bad options fail before any byte
    this.view = null;      // coded size W x H drawn at TW x TH
    this.buf = new Uint8Array(0);
    this.n = 0;
    this.header = null;
    this.parser = parseHeader(this, maxPixels);  // reads this.buf and this.n as they grow
    this.stream = null;
    this.drawn = -1;       // records (points and corrections) in the last picture
    this.band = null;      // coded values of a band of rows, for samples drawn through them
    this.finished = false;
    this.error = null;
    this.last = null;      // the last picture returned
  }

  get complete() { return this.finished; }

  _append(chunk) {
    if (this.n + chunk.length > this.buf.length) {
      const b = new Uint8Array(Math.max(2 * this.buf.length, this.n + chunk.length, 256));
      b.set(this.buf.subarray(0, this.n));
      this.buf = b;
    }
    this.buf.set(chunk, this.n);
    this.n += chunk.length;
  }

  push(chunk) {
    if (this.error) throw this.error;  // a broken file stays broken
    this._append(chunk instanceof Uint8Array ? chunk : new Uint8Array(chunk));
    try {
      return this._update(true);
    } catch (e) {
      this.error = e;
      throw e;
    }
  }

  _update(draw) {
    if (!this.header) {
      const parsed = this.parser.next();
      if (!parsed.done) return null;
      this.header = parsed.value;
      this.view = viewOf(this.header, this.size, this.maxPixels);
      this.stream = new StreamDecoder(this.header);
    }
    const h = this.header, end = h.streamStart + h.streamLength + 4;
    if (this.n > end) {
      throw new TriFormatError('trailing-data', `${this.n - end} bytes after the stream CRC`);
    }
    const complete = this.n === end;
    if (complete && !this.finished) {
      const crc = readU32(this.buf, end - 4);
      if (crc32(this.buf, h.streamStart, end - 4) !== crc) {
        throw new TriFormatError('stream-crc', 'stream CRC mismatch (the vertex data is damaged)');
      }
    }
    this.stream.advance(this.buf, this.n, complete);
    const completed = complete && !this.finished;
    this.finished = complete;
    const n = this.stream.records;
    if (!draw || this.stream.pts.n < h.corners.length) return null;
    if (n === this.drawn) {
      // every point had arrived before the stream CRC: the same picture, now checked
      return completed && this.last ? (this.last = { ...this.last, truncated: false }) : null;
    }
    this.drawn = n;
    this.last = this._picture(!complete);
    return this.last;
  }

  /**
   * Draw at another size from now on: `{width, height}`, `{scale}` or `{}` (the coded
   * size), checked against maxPixels; returns the picture of the records decoded so far
   * at that size, or null when there is none yet.
   */
  drawAt(size) {
    this.size = checkSize(size);
    if (!this.header) return null;
    this.view = viewOf(this.header, this.size, this.maxPixels);
    if (this.stream.pts.n < this.header.corners.length) return null;
    this.last = this._picture(!this.finished);
    return this.last;
  }

  _picture(truncated) {
    const h = this.header, s = this.stream, C = h.channels;
    const view = this.view, TW = view.TW, count = TW * view.TH;
    const mesh = s.current();
    // 8-bit samples without colour transform are drawn straight into the picture:
    // offset + step * v is exact in binary64 by the bound, and the stores clip. Other
    // samples are drawn as coded values into a band of rows, converted band by band.
    const direct = h.sampleCode === 0 && !h.transform && Math.abs(h.offset) + h.step * 2 ** 31 <= 2 ** 53;
    const pixels = direct ? new Uint8ClampedArray(count * C) : new ARRAYS[h.sampleCode](count * C);
    const rows = direct ? view.TH : Math.max(1, Math.floor(BAND_SAMPLES / (TW * C)));
    const bandSize = Math.min(view.TH, rows) * TW * C;
    if (!direct && !(this.band && this.band.length >= bandSize)) this.band = new Int32Array(bandSize);
    const done = direct ? () => {} : (y0, n) => toSamples(h, this.band, n * TW, pixels, y0 * TW * C);
    const drawing = direct
      ? new Drawing(pixels, h.step, h.offset, h.step > 0 ? new Uint8Array(pixels.buffer) : null)
      : new Drawing(this.band);
    mesh.draw(drawing, view, rows, done);
    if (h.voids) applyVoids(h, h.voids, pixels, TW, view.TH);
    return {
      width: TW, height: view.TH, codedWidth: h.width, codedHeight: h.height,
      channels: h.channels, sampleType: h.sampleType,
      levels: h.levels, levelsComplete: s.level, points: s.pts.n, nPoints: h.nPoints,
      pixels: direct ? new Uint8Array(pixels.buffer) : pixels, truncated, chunks: h.chunks,
    };
  }

  _mesh() {
    const h = this.header, s = this.stream, pts = s.pts;
    const points = new Int32Array(2 * pts.n);
    for (let i = 0; i < pts.n; i++) { points[2 * i] = pts.x[i]; points[2 * i + 1] = pts.y[i]; }
    return {
      width: h.width, height: h.height, channels: h.channels, sampleType: h.sampleType,
      points, values: toSamples(h, pts.v, pts.n), coded: pts.v.slice(0, pts.n * h.channels),
      triangles: s.current().triangles(), truncated: !this.finished,
    };
  }
}

/**
 * The header of a file from its first bytes: width, height, channels, sampleType,
 * levels, levelPoints, nPoints, grid, step, offset, transform, metric, chunks,
 * streamStart, streamLength. Throws TriFormatError if the bytes end inside it.
 */
export function readHeader(bytes, { maxPixels = MAX_PIXELS } = {}) {
  const data = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  const parsed = parseHeader({ buf: data, n: data.length }, maxPixels).next();
  if (!parsed.done) throw new TriFormatError(null, 'the file ends inside its header');
  return parsed.value;
}

function decoderFor(bytes, options) {
  const data = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  const dec = new TriDecoder(options);
  dec.buf = data;
  dec.n = data.length;
  dec._update(false);
  if (!dec.header) throw new TriFormatError(null, 'the file ends inside its header');
  if (dec.stream.pts.n < dec.header.corners.length) {
    throw new TriFormatError(null, 'the file ends before its corners');
  }
  if (options && options.strict && !dec.finished) {
    throw new TriFormatError(null, 'the file ends before its stream CRC');
  }
  return dec;
}

/**
 * Decode a whole file (or a prefix of one: then `truncated` is true and the picture is
 * that of the records the prefix holds). Options: maxPixels, strict (a prefix throws),
 * width and height (or scale): the mesh drawn at that size (section 9).
 */
export function decode(bytes, options = {}) {
  const dec = decoderFor(bytes, options);
  return dec._picture(!dec.finished);
}

/** The mesh of a file: points (x, y interleaved), values (samples), triangles. */
export function decodeMesh(bytes, options = {}) {
  return decoderFor(bytes, options)._mesh();
}

/** Pictures of a ReadableStream of a file's bytes, one each time more can be drawn. */
export async function* decodeStream(stream, options = {}) {
  const dec = new TriDecoder(options);
  const reader = stream.getReader();
  try {
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      const picture = dec.push(value);
      if (picture) yield picture;
    }
  } finally {
    reader.releaseLock();
  }
  if (!dec.header) throw new TriFormatError(null, 'the stream ends inside the header');
  if (options.strict && !dec.complete) throw new TriFormatError(null, 'the stream ends before its CRC');
}

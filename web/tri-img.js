// <tri-img src="photo.tri" alt="..."> : a .tri picture that behaves like <img>, streamed
// and painted each time more of it arrives.
//
// Size, as <img>: the picture's own size in CSS pixels (its intrinsic size, known as soon
// as the header is read), or the `width`/`height` attributes (presentational: any CSS
// width/height wins), or CSS; given one dimension, the other follows the picture's aspect
// ratio. The canvas holds the box's device pixels (devicePixelRatio), and the mesh is
// drawn at that size (tri.js's drawing at any size), so the picture is sharp at any zoom;
// only a box of more device pixels than the decoder's limit gets the picture scaled.
// 16-bit and float samples are mapped to 8 bits as display.js says (`range="lo hi"` fixes
// the range of i16/float images).
//
// Events, as <img>: `load` once the file has ended with a picture (`complete` then true),
// `error` when it cannot be shown (HTTP error, network error, a bad or empty file; the
// element then shows its broken state: an icon and the `alt` text, `:state(broken)` in
// CSS; `error` holds the reason and the event's detail.error too). `tri-progress` after
// each piece of the file (detail: bytes, painted, points, nPoints, levelsComplete,
// truncated). Properties: `picture` (the last picture of tri.js), `naturalWidth`,
// `naturalHeight`, `complete`, `error`, `bytesReceived`, and `src`, `alt`, `width`,
// `height` reflecting their attributes.
import { TriDecoder, TriFormatError } from './tri.js';
import { toRGBA } from './display.js';

// contain: size + contain-intrinsic-size make the box size itself as a replaced element
// of the picture's size; aspect-ratio transfers one given dimension to the other.
// overflow: hidden keeps the content's size out of the box's automatic minimum size.
const STYLE = `
:host { display: inline-block; overflow: hidden; contain: size; contain-intrinsic-size: 0 0 }
:host([hidden]) { display: none }
canvas { display: block; width: 100%; height: 100% }
.broken { display: none; align-items: flex-start; gap: 2px; font: 13px sans-serif; color: #555 }
:host(:state(broken)) { contain: none; outline: 1px solid #c0c0c0; outline-offset: -1px }
:host(:state(broken)) canvas { display: none }
:host(:state(broken)) .broken { display: inline-flex }
`;
// A torn picture, 16x16, as the browsers' broken-image icon.
const BROKEN_ICON = '<svg width="16" height="16" viewBox="0 0 16 16" aria-hidden="true">' +
  '<path d="M1.5 1.5h13v7l-3 2-3-2-3 2-4-2z" fill="#eee" stroke="#888"/>' +
  '<path d="M1.5 11.5l4 2 3-2 3 2 3-2v3h-13z" fill="#eee" stroke="#888"/></svg>';

/** A non-negative integer attribute (as <img>'s width/height), or null. */
function dimension(value) {
  if (value === null || !/^\s*\d+/.test(value)) return null;
  return parseInt(value, 10);
}

export class TriImg extends HTMLElement {
  static get observedAttributes() { return ['src', 'range', 'width', 'height', 'alt']; }

  constructor() {
    super();
    this._internals = this.attachInternals();
    const root = this.attachShadow({ mode: 'open' });
    root.innerHTML = `<style>${STYLE}</style><style></style><canvas part="canvas"></canvas>` +
      `<span class="broken" part="broken">${BROKEN_ICON}<span></span></span>`;
    this._sizeStyle = root.querySelectorAll('style')[1];
    this.canvas = root.querySelector('canvas');
    this._altText = root.querySelector('.broken span');
    this.picture = null;
    this.naturalWidth = 0;
    this.naturalHeight = 0;
    this.bytesReceived = 0;
    this.complete = false;
    this.error = null;
    this._abort = null;
    this._decoder = null; // tri.js's decoder of the current file
    this._device = null;  // [width, height] of the box in device pixels
    this._box = null;     // [width, height] of the box in CSS pixels
    this._ratio = null;   // the media query of the current devicePixelRatio
    this._ratioChanged = () => this._resized(null);
    this._resize = new ResizeObserver((entries) => this._resized(entries.at(-1)));
  }

  connectedCallback() {
    this._resize.observe(this);
    this._layout();
    if (!this._abort && this.src) this._load(this.src);
  }

  disconnectedCallback() {
    this._resize.disconnect();
    if (this._ratio) this._ratio.removeEventListener('change', this._ratioChanged);
    if (this._abort) this._abort.abort();
    this._abort = null;
  }

  attributeChangedCallback(name, old, value) {
    if (name === 'src' && this.isConnected && value && value !== old) this._load(value);
    if (name === 'range' && this.picture) this._paint(this.picture);
    if (name === 'width' || name === 'height') this._layout();
    if (name === 'alt') this._altText.textContent = value ?? '';
  }

  get src() { return this.getAttribute('src') ?? ''; }
  set src(v) { this.setAttribute('src', v); }
  get alt() { return this.getAttribute('alt') ?? ''; }
  set alt(v) { this.setAttribute('alt', v); }

  /** As <img>: the rendered width once laid out, else the attribute's, else the natural. */
  get width() { return this._shown(0) ?? dimension(this.getAttribute('width')) ?? this.naturalWidth; }
  set width(v) { this.setAttribute('width', String(v)); }
  get height() { return this._shown(1) ?? dimension(this.getAttribute('height')) ?? this.naturalHeight; }
  set height(v) { this.setAttribute('height', String(v)); }

  _shown(axis) {
    if (!this.isConnected) return null;
    const r = this.getBoundingClientRect();
    return r.width || r.height ? Math.round(axis ? r.height : r.width) : null;
  }

  get range() {
    const r = (this.getAttribute('range') || '').trim().split(/\s+/).map(Number);
    return r.length === 2 && r.every(Number.isFinite) ? r : null;
  }

  /** The size rules of the shadow's :host, below any author CSS, as <img>'s hints. */
  _layout() {
    const w = dimension(this.getAttribute('width')), h = dimension(this.getAttribute('height'));
    const rules = [];
    if (w !== null) rules.push(`width: ${w}px`);
    if (h !== null) rules.push(`height: ${h}px`);
    const [nw, nh] = [this.naturalWidth, this.naturalHeight];
    if (nw && nh) rules.push(`contain-intrinsic-size: ${nw}px ${nh}px`, `aspect-ratio: ${nw} / ${nh}`);
    else if (w && h) rules.push(`aspect-ratio: ${w} / ${h}`);  // before the header, as <img>
    this._sizeStyle.textContent = `:host { ${rules.join('; ')} }`;
  }

  // CSS pixels times devicePixelRatio (devicePixelContentBoxSize ignores an emulated
  // ratio); a change of ratio alone (zoom, another screen) resizes no box: watched apart.
  _resized(entry) {
    if (entry) this._box = [entry.contentRect.width, entry.contentRect.height];
    if (!this._box) return;
    const ratio = window.devicePixelRatio || 1;
    this._device = this._box.map((v) => Math.round(v * ratio));
    if (this._ratio) this._ratio.removeEventListener('change', this._ratioChanged);
    this._ratio = matchMedia(`(resolution: ${ratio}dppx)`);
    this._ratio.addEventListener('change', this._ratioChanged, { once: true });
    this._drawAtDevice();
  }

  // The box as laid out now: a file may arrive before the ResizeObserver's first report
  // (it waits for a frame, which a loaded machine or a hidden page delays), and a picture
  // drawn at its coded size would then fire `load` at the wrong size.
  _measure() {
    if (!this.isConnected) return;
    const style = getComputedStyle(this);
    const box = [parseFloat(style.width), parseFloat(style.height)];
    if (!box.every((v) => v > 0)) return;
    if (this._box && box[0] === this._box[0] && box[1] === this._box[1]) return;
    this._resized({ contentRect: { width: box[0], height: box[1] } });
  }

  /** Have the decoder draw at the box's device pixels from now on; repaint. */
  _drawAtDevice() {
    const decoder = this._decoder;
    if (!decoder || this.error) return;
    const [W, H] = this._device ?? [0, 0];
    let picture;
    try {
      picture = decoder.drawAt(W > 0 && H > 0 ? { width: W, height: H } : {});
    } catch (error) {  // more device pixels than the decoder draws: the coded size, scaled
      if (!(error instanceof TriFormatError || error instanceof RangeError)) throw error;
      picture = decoder.drawAt({});
    }
    if (picture) this._paint(picture);
  }

  _setState(broken) {
    if (broken) this._internals.states.add('broken');
    else this._internals.states.delete('broken');
  }

  _natural(width, height) {
    if (width === this.naturalWidth && height === this.naturalHeight) return;
    this.naturalWidth = width;
    this.naturalHeight = height;
    this._layout();
  }

  async _load(src) {
    if (this._abort) this._abort.abort();
    const abort = new AbortController();
    this._abort = abort;
    this.picture = null;
    this.bytesReceived = 0;
    this.complete = false;
    this.error = null;
    this._decoder = null;
    this._setState(false);
    this._natural(0, 0);
    try {
      const response = await fetch(src, { signal: abort.signal });
      if (!response.ok) throw new Error(`${src}: HTTP ${response.status} ${response.statusText}`.trim());
      const reader = response.body.getReader();
      const decoder = this._decoder = new TriDecoder();
      this._measure();
      this._drawAtDevice();
      for (;;) {
        const { done, value } = await reader.read();
        if (done) break;
        this.bytesReceived += value.length;
        const picture = decoder.push(value);
        if (decoder.header) this._natural(decoder.header.width, decoder.header.height);
        if (picture) this._paint(picture);
        this.dispatchEvent(new CustomEvent('tri-progress', {
          detail: { bytes: this.bytesReceived, painted: !!picture,
            points: this.picture ? this.picture.points : 0,
            nPoints: this.picture ? this.picture.nPoints : 0,
            levelsComplete: this.picture ? this.picture.levelsComplete : 0,
            truncated: !decoder.complete },
        }));
      }
      if (!this.picture) throw new Error(`${src}: the file ends before anything can be drawn`);
      this._measure();
      this.complete = true;
      this.dispatchEvent(new Event('load'));
    } catch (error) {
      if (abort.signal.aborted) return;
      this.error = error;
      this.complete = true;
      this._setState(true);
      this.dispatchEvent(new CustomEvent('error', { detail: { error } }));
    }
  }

  _paint(picture) {
    this.picture = picture;
    const { width, height } = picture;
    const [W, H] = this._device && this._device[0] > 0 && this._device[1] > 0 ? this._device : [width, height];
    if (this.canvas.width !== W || this.canvas.height !== H) {
      this.canvas.width = W;
      this.canvas.height = H;
    }
    const ctx = this.canvas.getContext('2d');
    const image = new ImageData(toRGBA(picture, this.range), width, height);
    if (W === width && H === height) {
      ctx.putImageData(image, 0, 0);
      return;
    }
    if (!this._native || this._native.width !== width || this._native.height !== height) {
      this._native = new OffscreenCanvas(width, height);
    }
    this._native.getContext('2d').putImageData(image, 0, 0);
    ctx.imageSmoothingQuality = 'high';
    ctx.clearRect(0, 0, W, H);
    ctx.drawImage(this._native, 0, 0, W, H);
  }
}

if (!customElements.get('tri-img')) customElements.define('tri-img', TriImg);

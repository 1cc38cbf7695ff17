// <tri-img src="photo.tri"> : streams a .tri file and paints each picture as it arrives.
//
// The canvas fills the element when the element has a size (CSS width/height), at the
// device's pixel ratio; an element without one takes the image's size in CSS pixels.
// A picture of the same size as the canvas is put as is (pixel for pixel); otherwise it
// is scaled by the canvas's drawImage. 16-bit and float samples are mapped to 8 bits as
// described in display.js (`range="lo hi"` fixes the range of i16/float images).
//
// Events: `tri-progress` after each painted picture (detail: bytes, points, nPoints,
// levelsComplete, truncated), `load` once the file is complete, `error` (detail: error).
// Properties: `picture` (the last picture of tri.js), `bytesReceived`, `complete`.
import { TriDecoder } from './tri.js';
import { toRGBA } from './display.js';

const STYLE = ':host{display:inline-block;overflow:hidden}canvas{display:block;width:100%;height:100%}';

export class TriImg extends HTMLElement {
  static get observedAttributes() { return ['src', 'range']; }

  constructor() {
    super();
    const root = this.attachShadow({ mode: 'open' });
    root.innerHTML = `<style>${STYLE}</style><canvas part="canvas"></canvas>`;
    this.canvas = root.querySelector('canvas');
    this.picture = null;
    this.bytesReceived = 0;
    this.complete = false;
    this._abort = null;
    this._resize = new ResizeObserver(() => this.picture && this._paint(this.picture));
  }

  connectedCallback() {
    this._resize.observe(this);
    if (!this._abort && this.getAttribute('src')) this._load(this.getAttribute('src'));
  }

  disconnectedCallback() {
    this._resize.disconnect();
    if (this._abort) this._abort.abort();
    this._abort = null;
  }

  attributeChangedCallback(name, old, value) {
    if (name === 'src' && this.isConnected && value && value !== old) this._load(value);
    if (name === 'range' && this.picture) this._paint(this.picture);
  }

  get src() { return this.getAttribute('src'); }
  set src(v) { this.setAttribute('src', v); }

  get range() {
    const r = (this.getAttribute('range') || '').trim().split(/\s+/).map(Number);
    return r.length === 2 && r.every(Number.isFinite) ? r : null;
  }

  async _load(src) {
    if (this._abort) this._abort.abort();
    const abort = new AbortController();
    this._abort = abort;
    this.picture = null;
    this.bytesReceived = 0;
    this.complete = false;
    try {
      const response = await fetch(src, { signal: abort.signal });
      if (!response.ok) throw new Error(`${src}: HTTP ${response.status}`);
      const reader = response.body.getReader();
      const decoder = new TriDecoder();
      for (;;) {
        const { done, value } = await reader.read();
        if (done) break;
        this.bytesReceived += value.length;
        const picture = decoder.push(value);
        if (picture) this._paint(picture);
        this.dispatchEvent(new CustomEvent('tri-progress', {
          detail: { bytes: this.bytesReceived, painted: !!picture,
            points: this.picture ? this.picture.points : 0,
            nPoints: this.picture ? this.picture.nPoints : 0,
            levelsComplete: this.picture ? this.picture.levelsComplete : 0,
            truncated: !decoder.complete },
        }));
      }
      this.complete = decoder.complete;
      this.dispatchEvent(new Event('load'));
    } catch (error) {
      if (abort.signal.aborted) return;
      this.dispatchEvent(new CustomEvent('error', { detail: { error } }));
    }
  }

  _paint(picture) {
    this.picture = picture;
    const { width, height } = picture;
    const cw = this.clientWidth, ch = this.clientHeight;
    const sized = cw > 0 && ch > 0;
    const ratio = window.devicePixelRatio || 1;
    const W = sized ? Math.round(cw * ratio) : width;
    const H = sized ? Math.round(ch * ratio) : height;
    if (!sized) {
      this.canvas.style.width = `${width}px`;
      this.canvas.style.height = `${height}px`;
    }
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

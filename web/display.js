// Pictures of tri.js -> 8-bit RGBA for a canvas. The mapping, per sample type:
//   u8          as is;
//   u16         round(v * 255 / 65535), that is floor((v + 128) / 257) (the 8-bit value
//               whose 16-bit expansion v8 * 257 is nearest);
//   i16, f32,   linear from [lo, hi] to [0, 255], rounded half up and clipped, where
//   f64         [lo, hi] is `range` if given (the element's `range="lo hi"` attribute),
//               else the picture's own minimum and maximum (a constant picture is 0);
// then by channels: 1 gray, 2 gray + alpha, 3 RGB, 4 RGBA; opaque unless there is alpha.

/** [lo, hi] of the samples (NaN-free by the format: every sample is finite). */
function extent(pixels) {
  let lo = Infinity, hi = -Infinity;
  for (let i = 0; i < pixels.length; i++) {
    const v = pixels[i];
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}

/** 8-bit samples of a picture (same length as its pixels). */
export function to8bit(picture, range = null) {
  const { pixels, sampleType } = picture;
  if (sampleType === 'u8') return pixels;
  const out = new Uint8ClampedArray(pixels.length);
  if (sampleType === 'u16') {
    for (let i = 0; i < pixels.length; i++) out[i] = Math.floor((pixels[i] + 128) / 257);
    return out;
  }
  const [lo, hi] = range ?? extent(pixels);
  if (!(hi > lo)) return out;
  const scale = 255 / (hi - lo);
  // Uint8ClampedArray clips; the explicit floor makes the rounding half up, not to even
  for (let i = 0; i < pixels.length; i++) out[i] = Math.floor((pixels[i] - lo) * scale + 0.5);
  return out;
}

/** RGBA bytes (width * height * 4) of a picture, by the mapping above. */
export function toRGBA(picture, range = null, out = null) {
  const n = picture.width * picture.height, C = picture.channels;
  const s = to8bit(picture, range);
  const rgba = out ?? new Uint8ClampedArray(4 * n);
  if (C === 1) {
    for (let i = 0, j = 0; i < n; i++, j += 4) {
      const v = s[i];
      rgba[j] = v; rgba[j + 1] = v; rgba[j + 2] = v; rgba[j + 3] = 255;
    }
  } else if (C === 2) {
    for (let i = 0, j = 0; i < n; i++, j += 4) {
      const v = s[2 * i];
      rgba[j] = v; rgba[j + 1] = v; rgba[j + 2] = v; rgba[j + 3] = s[2 * i + 1];
    }
  } else if (C === 3) {
    for (let i = 0, j = 0, k = 0; i < n; i++, j += 4, k += 3) {
      rgba[j] = s[k]; rgba[j + 1] = s[k + 1]; rgba[j + 2] = s[k + 2]; rgba[j + 3] = 255;
    }
  } else {
    rgba.set(s);
  }
  return rgba;
}

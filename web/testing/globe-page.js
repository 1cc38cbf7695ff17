// The page side of testing/globe.mjs: terrain providers over a layer, a globe that shows
// one, heights sampled through one. Exposed as window.globe once loaded. Opened by hand
// with ?provider=tri (or quantized-mesh) it shows the layer served at /layer/:
//   node web/serve.mjs --mount /layer/=DIR, then http://127.0.0.1:8000/testing/globe.html?provider=tri
import { TriTerrainProvider } from '../tri-terrain.js';

const Cesium = window.Cesium;
let widget = null;

/** The provider `kind` ('tri' or 'quantized-mesh') of the layer at `url`. */
function provider(kind, url) {
  if (kind === 'tri') return TriTerrainProvider.fromUrl(url, { Cesium, requestVertexNormals: true });
  if (kind === 'quantized-mesh') return Cesium.CesiumTerrainProvider.fromUrl(url, { requestVertexNormals: true });
  throw new Error(`unknown provider ${kind}: tri or quantized-mesh`);
}

/** Whether this browser can make a WebGL context (Cesium needs WebGL 1 or 2). */
function webgl() {
  const canvas = document.createElement('canvas');
  return Boolean(canvas.getContext('webgl2') || canvas.getContext('webgl'));
}

/** Show the layer at `url` through provider `kind`, looking at `bounds` (degrees: west,
 * south, east, north) from `pitch` degrees (-90: straight down), lit from the north-west;
 * resolves once every tile in view has loaded (or after `timeout` ms) to {tilesLoaded,
 * ms, errors (the provider's errorEvent messages)}. */
async function show(url, kind, bounds, { timeout = 30000, pitch = -50, exaggeration = 1, contours = 50 } = {}) {
  const terrainProvider = await provider(kind, url);
  const errors = [];
  terrainProvider.errorEvent.addEventListener((e) => errors.push(e.message));
  if (widget) widget.destroy();
  widget = new Cesium.CesiumWidget('globe', {
    terrainProvider, baseLayer: false, skyBox: false, skyAtmosphere: false,
    creditContainer: document.createElement('div'), requestRenderMode: false,
    contextOptions: { webgl: { preserveDrawingBuffer: true } },
  });
  const { scene } = widget;
  scene.globe.baseColor = Cesium.Color.fromCssColorString('#c9c2a6');
  scene.globe.enableLighting = true;
  scene.globe.lightingFadeOutDistance = 0;  // shade the relief at any distance
  scene.globe.lightingFadeInDistance = 1;
  scene.globe.showGroundAtmosphere = false;
  scene.globe.material = Cesium.Material.fromType('ElevationContour', {
    color: Cesium.Color.fromCssColorString('#5b4a32').withAlpha(0.6), spacing: contours, width: 1,
  });
  scene.verticalExaggeration = exaggeration;
  const [west, south, east, north] = bounds;
  const target = Cesium.Cartesian3.fromDegrees((west + east) / 2, (south + north) / 2);
  const radius = Cesium.Cartesian3.distance(Cesium.Cartesian3.fromDegrees(west, south), Cesium.Cartesian3.fromDegrees(east, north));
  // light travelling south-east and down, in the local east-north-up frame
  const frame = Cesium.Transforms.eastNorthUpToFixedFrame(target);
  const direction = Cesium.Matrix4.multiplyByPointAsVector(frame, new Cesium.Cartesian3(1, -1, -1), new Cesium.Cartesian3());
  scene.light = new Cesium.DirectionalLight({ direction: Cesium.Cartesian3.normalize(direction, direction) });
  widget.camera.lookAt(target, new Cesium.HeadingPitchRange(0, Cesium.Math.toRadians(pitch), radius));
  widget.camera.lookAtTransform(Cesium.Matrix4.IDENTITY);  // the mouse moves the camera freely again
  const start = performance.now();
  const tilesLoaded = await new Promise((resolve) => {
    const timer = setTimeout(() => resolve(false), timeout);
    const check = () => {
      if (scene.globe.tilesLoaded && performance.now() - start > 500) {
        clearTimeout(timer);
        resolve(true);
      } else {
        requestAnimationFrame(check);
      }
    };
    check();
  });
  widget.render();
  return { tilesLoaded, ms: Math.round(performance.now() - start), errors };
}

/** Mean and standard deviation of the drawn globe's luma (0..255): a globe drawn flat
 * in one colour has no spread. */
function pixels() {
  const canvas = widget.scene.canvas;
  const copy = new OffscreenCanvas(canvas.width, canvas.height);
  const g = copy.getContext('2d');
  g.drawImage(canvas, 0, 0);
  const { data } = g.getImageData(0, 0, canvas.width, canvas.height);
  let sum = 0;
  let squares = 0;
  const n = data.length / 4;
  for (let i = 0; i < data.length; i += 4) {
    const y = 0.299 * data[i] + 0.587 * data[i + 1] + 0.114 * data[i + 2];
    sum += y;
    squares += y * y;
  }
  const mean = sum / n;
  return { mean, std: Math.sqrt(Math.max(0, squares / n - mean * mean)) };
}

/** Heights (metres) that sampleTerrainMostDetailed gives at [lon, lat] degrees. */
async function sample(url, kind, lonLats) {
  const terrainProvider = await provider(kind, url);
  const positions = lonLats.map(([lon, lat]) => Cesium.Cartographic.fromDegrees(lon, lat));
  await Cesium.sampleTerrainMostDetailed(terrainProvider, positions, true);
  return positions.map((p) => p.height);
}

window.globe = { webgl, show, sample, pixels };
window.ready = true;

const asked = new URLSearchParams(location.search).get('provider');
if (asked) {
  const layer = await (await fetch('/layer/layer.json')).json();
  await show('/layer/', asked, layer.bounds);
}

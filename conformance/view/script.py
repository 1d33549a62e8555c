"""The JavaScript of the ``famc-view`` page: unpacking, three.js scenes, playback controls.

It undoes the packing of :mod:`famc.conformance.view.data` (inflate, byte
planes, differences modulo 2^16, the 16-bit grid), shows the original and
the decoded animation in two viewports of one canvas sharing one camera
(OrbitControls), colours the decoded vertices by their error, and plays the
frames at the stream's rate.  ``#frame=N`` in the URL shows frame N paused
(the tests screenshot two of them); ``#pause`` starts paused at frame 0.
When a frame has been drawn, ``<body>`` gets ``data-state="ready"``,
``data-frame`` and ``data-probe`` (the sum of the decoded positions shown
and of their error codes, which the tests compare with Python's unpacking).
Errors go to ``window.famcFail`` (:mod:`famc.conformance.view.page`).
"""

SCRIPT = r"""// famc-view: plays the animation packed by famc.conformance.view.data (see its docstring
// for the packing this script undoes).  three.js comes from the page's import map.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const started = performance.now();
const D = JSON.parse(document.getElementById('famc-data').textContent);
const F = D.frames, V = D.vertices, N = V * 3;
const $ = (id) => document.getElementById(id);

// Deflated base64 -> bytes with the browser's own inflater (works offline).
async function inflate(b64) {
  const response = await fetch('data:application/octet-stream;base64,' + b64);
  const stream = response.body.pipeThrough(new DecompressionStream('deflate'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

// A plane of low bytes then a plane of high bytes -> uint16.
async function inflateU16(b64) {
  const bytes = await inflate(b64), n = bytes.length >> 1, out = new Uint16Array(n);
  for (let i = 0; i < n; i++) out[i] = bytes[i] | (bytes[n + i] << 8);
  return out;
}

// Values come as trajectories (axis, vertex, frame): index (a * V + v) * F + t.
// Each frame was sent minus the previous one (mod 2^16): running sums along each trajectory.
function undoTemporal(q) {
  for (let run = 0; run < 3 * V; run++) {
    const base = run * F;
    for (let t = 1; t < F; t++) q[base + t] += q[base + t - 1];    // Uint16Array stores modulo 2^16
  }
  return q;
}

// The decoded frames were sent minus the original's (mod 2^16).
function undoAgainst(q, reference) {
  for (let i = 0; i < q.length; i++) q[i] += reference[i];
  return q;
}

function frameInto(q, t, out) {
  const lo = D.lo, step = D.step;
  for (let a = 0; a < 3; a++) {
    const base = a * V * F + t;
    for (let v = 0; v < V; v++) out[3 * v + a] = lo[a] + q[base + v * F] * step[a];
  }
}

// A stream may carry no faces (a point cloud): its vertices are then drawn as points.
function makeMesh(faces, colours) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(N), 3));
  if (colours) geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(N), 3));
  const color = colours ? 0xffffff : 0xc8c8c8, vertexColors = !!colours;
  if (faces.length === 0) {
    return new THREE.Points(geometry, new THREE.PointsMaterial({ color, vertexColors, size: 4, sizeAttenuation: false }));
  }
  geometry.setIndex(new THREE.BufferAttribute(faces, 1));
  return new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
    color, vertexColors, roughness: 0.75, metalness: 0.0, side: THREE.DoubleSide }));
}

function makeScene(mesh) {
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x303030);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 1.2));
  const light = new THREE.DirectionalLight(0xffffff, 2.0);
  scene.add(light, light.target, mesh);
  return { scene, mesh, light };
}

async function main() {
  const faces = new Uint32Array((await inflate(D.faces)).buffer);
  const original = D.original ? undoTemporal(await inflateU16(D.original)) : null;
  const decodedRaw = await inflateU16(D.decoded);
  const decoded = D.decodedMode === 'original' ? undoAgainst(decodedRaw, original) : undoTemporal(decodedRaw);
  const errors = D.error ? await inflate(D.error) : null;
  // The colour map is sRGB; three.js lights in linear space.
  const lut = new Float32Array(256 * 3), colour = new THREE.Color();
  D.colormap.forEach((c, i) => {
    colour.setRGB(c[0] / 255, c[1] / 255, c[2] / 255, THREE.SRGBColorSpace);
    lut.set([colour.r, colour.g, colour.b], 3 * i);
  });

  const views = [];
  if (original) views.push({ ...makeScene(makeMesh(faces, false)), q: original });
  views.push({ ...makeScene(makeMesh(faces, !!errors)), q: decoded, errors });

  const canvas = $('canvas');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setScissorTest(true);
  const centre = new THREE.Vector3(...D.centre), radius = D.radius;
  const camera = new THREE.PerspectiveCamera(35, 1, radius / 100, radius * 100);
  const up = new THREE.Vector3(...D.up);
  camera.up.copy(up);
  const side = new THREE.Vector3(...D.view).normalize();
  camera.position.copy(centre).addScaledVector(side, radius / Math.sin(THREE.MathUtils.degToRad(17.5)) * 0.85);
  const controls = new OrbitControls(camera, canvas);
  controls.target.copy(centre);
  controls.update();

  let frame = 0, playing = true, fps = D.fps, shown = -1, dirty = true, clock = 0, last = null;
  let pending = false;
  const slider = $('slider'), button = $('play'), fpsInput = $('fps');
  slider.max = String(F - 1);
  fpsInput.value = String(D.fps);

  function setFrame(t) {
    frame = Math.min(F - 1, Math.max(0, t | 0));
    dirty = true;
    request();
  }
  function setPlaying(p) {
    playing = p;
    button.textContent = p ? 'Pause' : 'Play';
    last = null;
    request();
  }
  function fromHash() {
    const m = /(?:^#|&)frame=(\d+)/.exec(location.hash);
    if (m) { setFrame(parseInt(m[1], 10)); clock = frame / fps; setPlaying(false); }
    else if (/(?:^#|&)pause\b/.test(location.hash)) setPlaying(false);
  }
  fromHash();
  window.addEventListener('hashchange', fromHash);
  button.addEventListener('click', () => setPlaying(!playing));
  slider.addEventListener('input', () => { setPlaying(false); setFrame(+slider.value); clock = frame / fps; });
  fpsInput.addEventListener('change', () => {
    const value = parseFloat(fpsInput.value);
    if (value > 0 && isFinite(value)) { fps = value; clock = frame / fps; } else fpsInput.value = String(fps);
  });
  window.addEventListener('keydown', (e) => {
    if (e.target === fpsInput) return;
    if (e.key === ' ') { setPlaying(!playing); e.preventDefault(); }
    if (e.key === 'ArrowRight') { setPlaying(false); setFrame((frame + 1) % F); }
    if (e.key === 'ArrowLeft') { setPlaying(false); setFrame((frame + F - 1) % F); }
  });
  controls.addEventListener('change', () => { dirty = true; request(); });
  new ResizeObserver(() => { dirty = true; request(); }).observe(canvas);

  function update() {
    for (const v of views) {
      const position = v.mesh.geometry.attributes.position;
      frameInto(v.q, frame, position.array);
      position.needsUpdate = true;
      if (v.mesh.isMesh) v.mesh.geometry.computeVertexNormals();
      v.mesh.geometry.computeBoundingSphere();
      if (v.errors) {
        const c = v.mesh.geometry.attributes.color;       // error codes come (vertex, frame)
        for (let i = 0; i < V; i++) {
          const k = 3 * v.errors[i * F + frame];
          c.array[3 * i] = lut[k]; c.array[3 * i + 1] = lut[k + 1]; c.array[3 * i + 2] = lut[k + 2];
        }
        c.needsUpdate = true;
      }
    }
    shown = frame;
    slider.value = String(frame);
    const seconds = (D.firstFrame + frame) / D.fps;
    $('frame').textContent = `frame ${D.firstFrame + frame} (${frame + 1}/${F}) · ${seconds.toFixed(2)} s`;
    if (D.frameMaxError) $('frame-error').textContent = `frame max error ${D.frameMaxError[frame].toPrecision(3)}`;
  }

  function render() {
    const width = canvas.clientWidth, height = canvas.clientHeight;
    renderer.setSize(width, height, false);
    const w = Math.floor(width / views.length);
    camera.aspect = w / Math.max(1, height);
    camera.updateProjectionMatrix();
    views.forEach((v, i) => {
      v.light.position.copy(camera.position);
      v.light.target.position.copy(controls.target);
      renderer.setViewport(i * w, 0, w, height);
      renderer.setScissor(i * w, 0, w, height);
      renderer.render(v.scene, camera);
    });
  }

  // A frame is requested only while playing or after a change: an idle page costs nothing.
  function request() {
    if (!pending) { pending = true; requestAnimationFrame(tick); }
  }
  function tick(now) {
    pending = false;
    if (playing) {
      if (last !== null) clock += (now - last) / 1000;
      last = now;
      const t = Math.floor(clock * fps) % F;
      if (t !== frame) setFrame(t);
    }
    if (frame !== shown) update();
    if (dirty) {
      render();
      dirty = false;
      document.body.dataset.frame = String(shown);
      document.body.dataset.probe = probe(views[views.length - 1], shown);
      if (document.body.dataset.state === 'loading') {
        document.body.dataset.state = 'ready';
        document.body.dataset.loadMs = String(Math.round(performance.now() - started));
      }
    }
    if (playing) request();
  }
  request();
}

// What the tests compare with Python's own unpacking: the sum of the shown decoded
// positions and of the error codes of the shown frame.
function probe(view, t) {
  let sum = 0, codes = 0;
  for (const x of view.mesh.geometry.attributes.position.array) sum += x;
  if (view.errors) for (let i = 0; i < V; i++) codes += view.errors[i * F + t];
  return `${sum} ${codes}`;
}

main().catch((e) => window.famcFail(e && e.stack ? e.stack : String(e)));
"""

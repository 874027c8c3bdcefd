// rotorsync view: the replay page's own code (an ES module; three.js and
// OrbitControls come from the page's import map, vendored, see README.md in
// this folder). The data is the JSON of <script id="rotorsync-data">, written
// by `rotorsync view` (crates/rotorsync-cli/src/commands/view.rs).
//
// World frame: x, y, altitude (metres), altitude up, as in the static plots.
// Test hooks (docs/viewer.md): ?t=SECONDS shows that instant, paused, and
// writes what the page holds into a pre element, id rotorsync-probe; ?bench=FRAMES
// times that many frames (update and draw, synchronised with the GPU).

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const D = JSON.parse(document.getElementById('rotorsync-data').textContent);

/** Bytes of a base64 string. */
function bytes(b64) {
  const s = atob(b64);
  const u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return u.buffer;
}
const f32 = (b64) => (b64 ? new Float32Array(bytes(b64)) : null);

const N = D.agents;
const times = new Float64Array(bytes(D.times));
const F = times.length;
const pos = f32(D.pos); // F × N × 3: x, y, altitude
const att = f32(D.att); // F × N × 3: φ, θ, ψ (glyphs only)
const ghost = f32(D.ghost); // F × N × 3: x_ref, y_ref, altitude_ref
const spread = f32(D.spread ? D.spread.values : null); // F × 4
const graphs = D.graphs.map((g) => ({ t: g.t, e: new Uint32Array(bytes(g.edges)) }));
const colourOf = D.colour_of;
const palette = D.palette.map((c) => new THREE.Color(c));
const glyphs = D.glyphs;
const leader = D.leader;
const T0 = times[0];
const T1 = times[F - 1];

// ---------------------------------------------------------------- the scene

const canvas = document.getElementById('scene');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xffffff);
scene.add(new THREE.HemisphereLight(0xffffff, 0x888888, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
sun.position.set(1, -2, 3);
scene.add(sun);

// Bounds of every position of the replay.
const lo = [Infinity, Infinity, Infinity];
const hi = [-Infinity, -Infinity, -Infinity];
for (let k = 0; k < pos.length; k += 3) {
  for (let c = 0; c < 3; c++) {
    const v = pos[k + c];
    if (Number.isFinite(v)) {
      lo[c] = Math.min(lo[c], v);
      hi[c] = Math.max(hi[c], v);
    }
  }
}
for (let c = 0; c < 3; c++) {
  if (!(lo[c] <= hi[c])) [lo[c], hi[c]] = [0, 1];
}
lo[2] = Math.min(lo[2], 0);
const extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 2);

/** A round step: 1, 2 or 5 × 10^k, about a tenth of `span`. */
function niceStep(span) {
  const raw = span / 10;
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

/** A text sprite (labels), `h` metres tall. */
function label(text, h, colour = '#222') {
  const c = document.createElement('canvas');
  const ctx = c.getContext('2d');
  ctx.font = '48px sans-serif';
  c.width = Math.ceil(ctx.measureText(text).width) + 16;
  c.height = 64;
  ctx.font = '48px sans-serif';
  ctx.fillStyle = colour;
  ctx.textBaseline = 'middle';
  ctx.fillText(text, 8, 32);
  const tex = new THREE.CanvasTexture(c);
  tex.colorSpace = THREE.SRGBColorSpace;
  const s = new THREE.Sprite(new THREE.SpriteMaterial({ map: tex, depthWrite: false }));
  s.scale.set((h * c.width) / c.height, h, 1);
  return s;
}

// Ground grid in metres, with labelled axes.
const step = niceStep(Math.max(hi[0] - lo[0], hi[1] - lo[1], 1) * 1.3);
const gx0 = Math.floor((lo[0] - 0.15 * extent) / step) * step;
const gx1 = Math.ceil((hi[0] + 0.15 * extent) / step) * step;
const gy0 = Math.floor((lo[1] - 0.15 * extent) / step) * step;
const gy1 = Math.ceil((hi[1] + 0.15 * extent) / step) * step;
{
  const v = [];
  for (let x = gx0; x <= gx1 + 1e-9; x += step) v.push(x, gy0, 0, x, gy1, 0);
  for (let y = gy0; y <= gy1 + 1e-9; y += step) v.push(gx0, y, 0, gx1, y, 0);
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.Float32BufferAttribute(v, 3));
  scene.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0xd8d8d8 })));
  const th = step * 0.35;
  const fmt = (v) => String(+(Math.abs(v) < step * 1e-6 ? 0 : v).toPrecision(6));
  for (let x = gx0; x <= gx1 + 1e-9; x += step) {
    const l = label(fmt(x), th, '#666');
    l.position.set(x, gy0 - th, 0);
    scene.add(l);
  }
  for (let y = gy0; y <= gy1 + 1e-9; y += step) {
    const l = label(fmt(y), th, '#666');
    l.position.set(gx0 - 1.5 * th, y, 0);
    scene.add(l);
  }
  const zTop = Math.max(hi[2], step) * 1.1;
  const axes = [
    [[gx0, gy0, 0], [gx1, gy0, 0], 0xc03030, 'x [m]', [gx1 + th, gy0, 0]],
    [[gx0, gy0, 0], [gx0, gy1, 0], 0x30a030, 'y [m]', [gx0, gy1 + th, 0]],
    [[gx0, gy1, 0], [gx0, gy1, zTop], 0x3050c0, 'altitude [m]', [gx0, gy1, zTop + th]],
  ];
  for (const [a, b, colour, text, at] of axes) {
    const g2 = new THREE.BufferGeometry();
    g2.setAttribute('position', new THREE.Float32BufferAttribute([...a, ...b], 3));
    scene.add(new THREE.Line(g2, new THREE.LineBasicMaterial({ color: colour })));
    const l = label(text, th * 1.2, '#' + new THREE.Color(colour).getHexString());
    l.position.set(...at);
    scene.add(l);
  }
  let zStep = niceStep(zTop * 1.2);
  while (zStep < th * 1.6) zStep *= 2;
  for (let z = zStep; z < zTop; z += zStep) {
    const l = label(String(+z.toPrecision(6)), th, '#666');
    l.position.set(gx0 - 1.5 * th, gy1, z);
    scene.add(l);
  }
}

// Size of an agent's glyph: a real quadrotor's span, or more in wide scenes.
const spacing = Math.max(hi[0] - lo[0], hi[1] - lo[1], 1) / Math.sqrt(Math.max(N, 1));
const size = Math.max(0.3, Math.min(extent / 25, spacing * 0.45));

/** A quadrotor glyph: two arms, four rotors, a nose on +x (body frame). */
function quadGlyph(colour) {
  const g = new THREE.Group();
  const mat = new THREE.MeshStandardMaterial({ color: colour, roughness: 0.6 });
  const dark = new THREE.MeshStandardMaterial({ color: 0x333333, roughness: 0.8 });
  const arm = new THREE.BoxGeometry(size * 1.45, size * 0.09, size * 0.06);
  for (const a of [Math.PI / 4, -Math.PI / 4]) {
    const m = new THREE.Mesh(arm, mat);
    m.rotation.z = a;
    g.add(m);
  }
  const rotor = new THREE.CylinderGeometry(size * 0.24, size * 0.24, size * 0.03, 20);
  for (let k = 0; k < 4; k++) {
    const m = new THREE.Mesh(rotor, dark);
    const a = Math.PI / 4 + (k * Math.PI) / 2;
    m.position.set(Math.cos(a) * size * 0.5, Math.sin(a) * size * 0.5, size * 0.06);
    m.rotation.x = Math.PI / 2;
    g.add(m);
  }
  const nose = new THREE.Mesh(new THREE.ConeGeometry(size * 0.09, size * 0.3, 12), mat);
  nose.rotation.z = -Math.PI / 2;
  nose.position.x = size * 0.28;
  g.add(nose);
  g.add(new THREE.Mesh(new THREE.SphereGeometry(size * 0.13, 16, 12), mat));
  return g;
}

const cur = new Float64Array(N * 3); // positions at the time shown
const curAtt = new Float64Array(N * 3);
const curGhost = new Float64Array(N * 3);
const matrix = new THREE.Matrix4();
const hidden = new THREE.Matrix4().makeScale(0, 0, 0);
let quads = null;
let points = null;
if (glyphs) {
  quads = [];
  for (let i = 0; i < N; i++) {
    const q = quadGlyph(palette[colourOf[i]]);
    scene.add(q);
    quads.push(q);
  }
} else {
  // One vertex per agent (a single draw call), drawn as a shaded disc.
  const disc = document.createElement('canvas');
  disc.width = disc.height = 64;
  const g = disc.getContext('2d');
  const grad = g.createRadialGradient(26, 26, 4, 32, 32, 30);
  grad.addColorStop(0, '#ffffff');
  grad.addColorStop(0.35, '#dddddd');
  grad.addColorStop(1, '#777777');
  g.fillStyle = grad;
  g.beginPath();
  g.arc(32, 32, 30, 0, 2 * Math.PI);
  g.fill();
  const geo = new THREE.BufferGeometry();
  const colours = new Float32Array(N * 3);
  for (let i = 0; i < N; i++) palette[colourOf[i]].toArray(colours, 3 * i);
  geo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(N * 3), 3).setUsage(THREE.DynamicDrawUsage));
  geo.setAttribute('color', new THREE.BufferAttribute(colours, 3));
  points = new THREE.Points(
    geo,
    new THREE.PointsMaterial({ size: size * 0.9, map: new THREE.CanvasTexture(disc), vertexColors: true, alphaTest: 0.5 }),
  );
  points.frustumCulled = false;
  scene.add(points);
}

// The leader: a ring around it and its name.
let leaderMark = null;
if (leader !== null) {
  leaderMark = new THREE.Group();
  const ring = new THREE.Mesh(
    new THREE.TorusGeometry(size * 1.05, size * 0.06, 8, 40),
    new THREE.MeshBasicMaterial({ color: palette[colourOf[leader]] }),
  );
  leaderMark.add(ring);
  const l = label(`leader ${D.ids[leader]}`, size * 0.8, '#' + palette[colourOf[leader]].getHexString());
  l.position.set(0, 0, size * 1.4);
  leaderMark.add(l);
  scene.add(leaderMark);
}

// Ghosts: each agent's desired position (its x_ref, y_ref, altitude_ref).
let ghosts = null;
if (ghost) {
  ghosts = new THREE.InstancedMesh(
    new THREE.OctahedronGeometry(size * 0.45, 0),
    new THREE.MeshBasicMaterial({ color: 0x5a5a5a, wireframe: true, transparent: true, opacity: 0.6 }),
    N,
  );
  ghosts.frustumCulled = false;
  scene.add(ghosts);
}

// Edges of the communication graph (j → i drawn as a segment).
const maxEdges = Math.max(0, ...graphs.map((g) => g.e.length / 2));
const edgeGeo = new THREE.BufferGeometry();
edgeGeo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(maxEdges * 6), 3));
const edges = new THREE.LineSegments(
  edgeGeo,
  new THREE.LineBasicMaterial({ color: 0x000000, transparent: true, opacity: Math.min(0.6, Math.max(0.04, 220 / Math.max(maxEdges, 1))) }),
);
edges.frustumCulled = false;
scene.add(edges);

// Trails: the last `trailSeconds` of each agent as line segments.
const trailCap = Math.max(2, Math.min(F, Math.floor(400000 / Math.max(N, 1))));
const trailGeo = new THREE.BufferGeometry();
trailGeo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(N * trailCap * 6), 3));
trailGeo.setAttribute('color', new THREE.BufferAttribute(new Float32Array(N * trailCap * 6), 3));
const trails = new THREE.LineSegments(trailGeo, new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, opacity: 0.7 }));
trails.frustumCulled = false;
scene.add(trails);

// ------------------------------------------------------------- the camera

const camera = new THREE.PerspectiveCamera(45, 1, extent / 1000, extent * 100);
camera.up.set(0, 0, 1);
const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
camera.position.set(centre.x - extent * 1.1, centre.y - extent * 1.7, centre.z + extent * 1.2);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.copy(centre);
controls.update();

function resize() {
  const w = window.innerWidth;
  const h = window.innerHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

// ------------------------------------------------------------- the state

const ui = {
  play: document.getElementById('play'),
  speed: document.getElementById('speed'),
  slider: document.getElementById('time'),
  now: document.getElementById('now'),
  trails: document.getElementById('trails'),
  trailLen: document.getElementById('trail-len'),
  edges: document.getElementById('edges'),
  ghosts: document.getElementById('ghosts'),
  follow: document.getElementById('follow'),
};
ui.slider.min = T0;
ui.slider.max = T1;
ui.slider.step = (T1 - T0) / 2000 || 1;
ui.trails.checked = N <= 64;
ui.edges.checked = maxEdges > 0 && maxEdges <= 2000;
ui.edges.disabled = maxEdges === 0;
ui.ghosts.checked = false;
ui.ghosts.disabled = !ghost;
ui.follow.disabled = leader === null;
ui.trailLen.value = String(Math.min(10, +(T1 - T0).toPrecision(3)));

let t = T0;
let playing = false;
let shownFrame = 0;
let shownWeight = 0;

/** The frame k and weight a with t between times[k] and times[k + 1]. */
function frameAt(time) {
  if (time <= times[0]) return [0, 0];
  if (time >= times[F - 1]) return [F - 1, 0];
  let a = 0;
  let b = F - 1;
  while (b - a > 1) {
    const m = (a + b) >> 1;
    if (times[m] <= time) a = m;
    else b = m;
  }
  return [a, (time - times[a]) / (times[b] - times[a])];
}

/** Values of `arr` (F × N × 3) at frame k, weight w, into `out`. */
function interp(arr, k, w, out, angles) {
  const o = k * N * 3;
  if (w === 0) {
    for (let j = 0; j < N * 3; j++) out[j] = arr[o + j];
    return;
  }
  const o2 = o + N * 3;
  for (let j = 0; j < N * 3; j++) {
    let d = arr[o2 + j] - arr[o + j];
    if (angles) d = Math.atan2(Math.sin(d), Math.cos(d));
    out[j] = arr[o + j] + d * w;
  }
}

const leaderPrev = new THREE.Vector3();

/** Puts every object of the scene at time `time`. */
function setTime(time) {
  const prevLeader = leader !== null ? leaderPrev.set(cur[3 * leader], cur[3 * leader + 1], cur[3 * leader + 2]).clone() : null;
  t = Math.min(Math.max(time, T0), T1);
  const [k, w] = frameAt(t);
  shownFrame = k;
  shownWeight = w;
  interp(pos, k, w, cur, false);
  if (quads) {
    if (att) interp(att, k, w, curAtt, true);
    for (let i = 0; i < N; i++) {
      const q = quads[i];
      const ok = Number.isFinite(cur[3 * i]) && Number.isFinite(cur[3 * i + 1]) && Number.isFinite(cur[3 * i + 2]);
      q.visible = ok;
      q.position.set(cur[3 * i], cur[3 * i + 1], cur[3 * i + 2]);
      // NED attitude seen in the (x, y, altitude) frame: Rz(ψ) Ry(−θ) Rx(−φ).
      if (att) q.rotation.set(-curAtt[3 * i], -curAtt[3 * i + 1], curAtt[3 * i + 2], 'ZYX');
    }
  } else {
    // A non-finite position (a diverged agent) is not drawn by WebGL.
    const p = points.geometry.attributes.position;
    p.array.set(cur);
    p.needsUpdate = true;
  }
  if (leaderMark) {
    leaderMark.position.set(cur[3 * leader], cur[3 * leader + 1], cur[3 * leader + 2]);
    leaderMark.visible = Number.isFinite(cur[3 * leader]);
  }
  if (ghosts) {
    ghosts.visible = ui.ghosts.checked;
    if (ghosts.visible) {
      interp(ghost, k, w, curGhost, false);
      for (let i = 0; i < N; i++) {
        const g = curGhost.subarray(3 * i, 3 * i + 3);
        if (g.every(Number.isFinite)) ghosts.setMatrixAt(i, matrix.makeTranslation(g[0], g[1], g[2]));
        else ghosts.setMatrixAt(i, hidden);
      }
      ghosts.instanceMatrix.needsUpdate = true;
    }
  }
  edges.visible = ui.edges.checked;
  if (edges.visible) {
    let g = graphs[0];
    for (const h of graphs) if (h.t <= t + 1e-12) g = h;
    const p = edgeGeo.attributes.position.array;
    const e = g.e;
    for (let m = 0; m < e.length; m++) {
      const a = 3 * e[m];
      p[3 * m] = cur[a];
      p[3 * m + 1] = cur[a + 1];
      p[3 * m + 2] = cur[a + 2];
    }
    edgeGeo.setDrawRange(0, e.length);
    edgeGeo.attributes.position.needsUpdate = true;
  }
  trails.visible = ui.trails.checked;
  if (trails.visible) updateTrails(k);
  if (ui.follow.checked && prevLeader && Number.isFinite(cur[3 * leader])) {
    const d = new THREE.Vector3(cur[3 * leader], cur[3 * leader + 1], cur[3 * leader + 2]).sub(prevLeader);
    if (Number.isFinite(d.x)) {
      camera.position.add(d);
      controls.target.add(d);
    }
  }
  ui.now.textContent = `t = ${t.toFixed(2)} s / ${+T1.toFixed(3)} s`;
  ui.slider.value = String(t);
  drawCursor();
}

/** Trail segments from the frames of the last trailSeconds up to now. */
function updateTrails(k) {
  const len = Math.max(0, parseFloat(ui.trailLen.value) || 0);
  let k0 = k;
  while (k0 > 0 && times[k0 - 1] >= t - len && k - k0 + 1 < trailCap) k0--;
  const p = trailGeo.attributes.position.array;
  const c = trailGeo.attributes.color.array;
  let s = 0;
  for (let i = 0; i < N; i++) {
    const col = palette[colourOf[i]];
    for (let j = k0; j <= k; j++) {
      const a = (j * N + i) * 3;
      const b = j < k ? ((j + 1) * N + i) * 3 : -1;
      const bx = b < 0 ? cur[3 * i] : pos[b];
      const by = b < 0 ? cur[3 * i + 1] : pos[b + 1];
      const bz = b < 0 ? cur[3 * i + 2] : pos[b + 2];
      const o = s * 6;
      p[o] = pos[a];
      p[o + 1] = pos[a + 1];
      p[o + 2] = pos[a + 2];
      p[o + 3] = bx;
      p[o + 4] = by;
      p[o + 5] = bz;
      c[o] = c[o + 3] = col.r;
      c[o + 1] = c[o + 4] = col.g;
      c[o + 2] = c[o + 5] = col.b;
      s++;
    }
  }
  trailGeo.setDrawRange(0, s * 2);
  trailGeo.attributes.position.needsUpdate = true;
  trailGeo.attributes.color.needsUpdate = true;
}

// -------------------------------------------------- the spread panel

const panel = document.getElementById('panel');
const pctx = panel.getContext('2d');
const plot = document.createElement('canvas');
plot.width = panel.width;
plot.height = panel.height;
const M = { l: 44, r: 8, t: 18, b: 20 };
let yLo = 0;
let yHi = 1;
const CH = ['x', 'y', 'h', 'ψ'];
const CH_COLOUR = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e'];
const xOf = (time) => M.l + ((time - T0) / Math.max(T1 - T0, 1e-12)) * (panel.width - M.l - M.r);
const yOf = (v) => panel.height - M.b - ((Math.log10(v) - yLo) / (yHi - yLo)) * (panel.height - M.t - M.b);
if (spread) {
  let mn = Infinity;
  let mx = -Infinity;
  for (const v of spread) {
    if (v > 0 && Number.isFinite(v)) {
      mn = Math.min(mn, v);
      mx = Math.max(mx, v);
    }
  }
  if (mn <= mx) {
    yLo = Math.floor(Math.log10(mn));
    yHi = Math.max(Math.ceil(Math.log10(mx)), yLo + 1);
  }
  const g = plot.getContext('2d');
  g.fillStyle = 'rgba(255,255,255,0.92)';
  g.fillRect(0, 0, plot.width, plot.height);
  g.font = '11px sans-serif';
  g.fillStyle = '#333';
  g.fillText(D.spread.label, M.l, 12);
  g.strokeStyle = '#ddd';
  const every = Math.ceil((yHi - yLo) / 6);
  for (let e = yLo; e <= yHi; e += every) {
    const y = yOf(10 ** e);
    g.beginPath();
    g.moveTo(M.l, y);
    g.lineTo(panel.width - M.r, y);
    g.stroke();
    g.fillText(`1e${e}`, 4, y + 4);
  }
  g.fillText(`${+T0.toFixed(2)} s`, M.l, panel.height - 5);
  g.fillText(`${+T1.toFixed(2)} s`, panel.width - M.r - 40, panel.height - 5);
  for (let c = 0; c < 4; c++) {
    g.strokeStyle = CH_COLOUR[c];
    g.beginPath();
    let pen = false;
    for (let k = 0; k < F; k++) {
      const v = spread[4 * k + c];
      if (!(v > 0 && Number.isFinite(v))) {
        pen = false;
        continue;
      }
      const x = xOf(times[k]);
      const y = yOf(v);
      if (pen) g.lineTo(x, y);
      else g.moveTo(x, y);
      pen = true;
    }
    g.stroke();
    g.fillStyle = CH_COLOUR[c];
    g.fillText(CH[c], panel.width - M.r - 60 + c * 14, 12);
  }
} else panel.style.display = 'none';

function drawCursor() {
  if (!spread) return;
  pctx.clearRect(0, 0, panel.width, panel.height);
  pctx.drawImage(plot, 0, 0);
  pctx.strokeStyle = '#000';
  pctx.beginPath();
  pctx.moveTo(xOf(t), M.t);
  pctx.lineTo(xOf(t), panel.height - M.b);
  pctx.stroke();
}

// -------------------------------------------------- controls and loop

function setPlaying(on) {
  playing = on;
  ui.play.textContent = on ? '❚❚ pause' : '▶ play';
}
ui.play.addEventListener('click', () => {
  if (!playing && t >= T1) setTime(T0);
  setPlaying(!playing);
});
ui.slider.addEventListener('input', () => setTime(parseFloat(ui.slider.value)));
for (const el of [ui.trails, ui.trailLen, ui.edges, ui.ghosts]) el.addEventListener('input', () => setTime(t));
window.addEventListener('keydown', (ev) => {
  if (ev.target instanceof HTMLInputElement && ev.target.type === 'number') return;
  if (ev.code === 'Space') {
    ev.preventDefault();
    ui.play.click();
  } else if (ev.code === 'ArrowRight' || ev.code === 'ArrowLeft') {
    ev.preventDefault();
    setPlaying(false);
    const d = ev.code === 'ArrowRight' ? 1 : -1;
    const steps = ev.shiftKey ? 10 : 1;
    const [k, w] = frameAt(t);
    const base = d > 0 ? k : w > 0 ? k + 1 : k;
    setTime(times[Math.min(Math.max(base + d * steps, 0), F - 1)]);
  }
});

let last = null;
function loop(now) {
  if (playing && last !== null) {
    const dt = ((now - last) / 1000) * parseFloat(ui.speed.value);
    setTime(t + dt);
    if (t >= T1) setPlaying(false);
  }
  last = now;
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(loop);
}

// -------------------------------------------------- test hooks

/** What the page holds at the time shown, read back from the scene. */
function probe(extra) {
  const held = new Array(N * 3);
  for (let i = 0; i < N; i++) {
    if (quads) {
      const p = quads[i].position;
      [held[3 * i], held[3 * i + 1], held[3 * i + 2]] = [p.x, p.y, p.z];
    } else {
      const m = points.geometry.attributes.position.array;
      [held[3 * i], held[3 * i + 1], held[3 * i + 2]] = [m[3 * i], m[3 * i + 1], m[3 * i + 2]];
    }
  }
  const out = {
    t,
    frame: shownFrame,
    frame_time: times[shownFrame],
    weight: shownWeight,
    frames: F,
    agents: N,
    glyphs,
    positions: held,
    errors: window.__rotorsyncErrors || [],
    ...extra,
  };
  const pre = document.createElement('pre');
  pre.id = 'rotorsync-probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
}

const params = new URLSearchParams(location.search);
const bench = parseInt(params.get('bench') || '0', 10);
if (params.has('t')) {
  setTime(parseFloat(params.get('t')));
  controls.update();
  renderer.render(scene, camera);
  probe({});
} else if (bench > 0) {
  // Every frame of the run: move the replay, draw, wait for the GPU.
  const gl = renderer.getContext();
  const px = new Uint8Array(4);
  const ms = [];
  let update = 0;
  for (let j = 0; j < bench; j++) {
    const a = performance.now();
    setTime(T0 + ((T1 - T0) * j) / Math.max(bench - 1, 1));
    update += performance.now() - a;
    renderer.render(scene, camera);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    ms.push(performance.now() - a);
  }
  const sorted = [...ms].sort((x, y) => x - y);
  const q = (p) => sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
  probe({ bench: { frames: bench, update_mean_ms: update / bench, mean_ms: ms.reduce((x, y) => x + y, 0) / ms.length, median_ms: q(0.5), p95_ms: q(0.95), max_ms: sorted[sorted.length - 1] } });
} else {
  setTime(T0);
}
document.title = D.title;
requestAnimationFrame(loop);

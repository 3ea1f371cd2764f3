"""The page ``wallslide view`` writes (:mod:`wallslide.viewer` fills in ``__TITLE__`` and ``__DATA__``): plain WebGL 1
and HTML, no library and no network.

It draws, at the frame the slider (or play) selects: the surfaces (translucent, with a 0.5 m grid), the path flown
so far and its reference, the cage (three great circles and the body axes) and its four rotors at the attitude, the
contact forces as arrows (normal: blue, friction: orange; one scale for the run, in the legend), and the impacts
(red crosses). The panel lists every column of trajectory.csv at that frame. Drag to orbit, wheel to zoom; space
plays and pauses, the arrow keys step.

With ``#probe`` in the address the page checks itself once drawn (for the tests in headless Chromium): it writes a
JSON line into ``<pre id="probe">`` with the drawn pixels, the vehicle's place on screen at the first frame and, after
moving the slider to the last frame by its own input event, there again, with any error the page met.
"""

PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:13px system-ui,sans-serif;margin:0;background:#f4f4f2;color:#222;display:flex;height:100vh}
#left{flex:1;display:flex;flex-direction:column;min-width:0}
#bar{display:flex;gap:8px;align-items:center;padding:6px 10px;background:#fff;border-bottom:1px solid #ccc}
#slider{flex:1}
canvas{flex:1;width:100%;min-height:0;display:block;cursor:grab}
#side{width:300px;overflow:auto;background:#fff;border-left:1px solid #ccc;padding:8px}
table{border-collapse:collapse;width:100%;font:12px ui-monospace,monospace}
td{padding:1px 4px;border-bottom:1px solid #eee}td:last-child{text-align:right}
h1{font-size:14px;margin:0 0 6px}.key span{display:inline-block;width:10px;height:10px;margin-right:4px}
#probe{display:none}
</style></head><body>
<div id="left">
<div id="bar"><button id="play">play</button><input id="slider" type="range" min="0" value="0" step="1">
<span id="time">t = 0 s</span>
<select id="speed"><option value="0.25">x0.25</option><option value="1" selected>x1</option>
<option value="4">x4</option></select></div>
<canvas id="view" width="900" height="640"></canvas></div>
<div id="side"><h1 id="title"></h1><div id="legend" class="key"></div><h1>at this frame</h1>
<table id="panel"></table><h1>impacts</h1><div id="impacts"></div></div>
<pre id="probe"></pre>
<script>
"use strict";
const errors = [];
window.addEventListener("error", e => errors.push(String(e.message || e)));
const consoleError = console.error.bind(console);
console.error = (...a) => { errors.push(a.map(String).join(" ")); consoleError(...a); };
const D = __DATA__;
const M = D.meta, F = M.frames;
const $ = id => document.getElementById(id);

// --- small matrix helpers (column-major 4x4, as WebGL takes them) ---
function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect,0,0,0, 0,f,0,0, 0,0,(far + near) * nf,-1, 0,0,2 * far * near * nf,0];
}
function lookAt(e, c, up) {
  let z = [e[0]-c[0], e[1]-c[1], e[2]-c[2]]; z = norm(z);
  let x = norm(cross(up, z)); const y = cross(z, x);
  return [x[0],y[0],z[0],0, x[1],y[1],z[1],0, x[2],y[2],z[2],0, -dot(x,e),-dot(y,e),-dot(z,e),1];
}
function mul(a, b) {
  const o = new Array(16).fill(0);
  for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) for (let k = 0; k < 4; k++) o[j*4+i] += a[k*4+i] * b[j*4+k];
  return o;
}
function cross(a, b) { return [a[1]*b[2]-a[2]*b[1], a[2]*b[0]-a[0]*b[2], a[0]*b[1]-a[1]*b[0]]; }
function dot(a, b) { return a[0]*b[0]+a[1]*b[1]+a[2]*b[2]; }
function norm(a) { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0]/n, a[1]/n, a[2]/n]; }
function add(a, b, s) { return [a[0]+s*b[0], a[1]+s*b[1], a[2]+s*b[2]]; }
function rotate(q, v) {  // v by the unit quaternion q = (w, x, y, z)
  const u = [q[1], q[2], q[3]], t = cross(u, v).map(x => 2 * x), c = cross(u, t);
  return [v[0] + q[0]*t[0] + c[0], v[1] + q[0]*t[1] + c[1], v[2] + q[0]*t[2] + c[2]];
}
const P = i => [D.p[3*i], D.p[3*i+1], D.p[3*i+2]];
const Q = i => [D.q[4*i], D.q[4*i+1], D.q[4*i+2], D.q[4*i+3]];

// --- the scene's extent: every frame's centre, its reference, the impacts ---
let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
for (let i = 0; i < F; i++) { const p = P(i); for (let k = 0; k < 3; k++) if (isFinite(p[k])) {
  lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); } }
const centre = [0, 1, 2].map(k => 0.5 * (lo[k] + hi[k]));
const extent = Math.max(1.0, ...[0, 1, 2].map(k => hi[k] - lo[k])) + 4 * M.r;
const forceScale = M.force_max > 0 ? 0.4 * extent / M.force_max : 0;  // m per N

// --- WebGL: one program for coloured lines and triangles ---
const canvas = $("view");
const gl = canvas.getContext("webgl", {alpha: false, antialias: true, preserveDrawingBuffer: true});
if (!gl) throw new Error("this browser gives no WebGL context");
function shader(type, src) {
  const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}
const prog = gl.createProgram();
gl.attachShader(prog, shader(gl.VERTEX_SHADER,
  "attribute vec3 pos; attribute vec4 col; uniform mat4 mvp; varying vec4 c;" +
  "void main(){ gl_Position = mvp * vec4(pos, 1.0); c = col; }"));
gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, "precision mediump float; varying vec4 c; void main(){ gl_FragColor = c; }"));
gl.linkProgram(prog);
if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
gl.useProgram(prog);
const aPos = gl.getAttribLocation(prog, "pos"), aCol = gl.getAttribLocation(prog, "col");
const uMvp = gl.getUniformLocation(prog, "mvp");
const buffer = gl.createBuffer();
function draw(mode, verts) {  // verts: [x, y, z, r, g, b, a, ...]
  if (!verts.length) return;
  gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(verts), gl.DYNAMIC_DRAW);
  gl.enableVertexAttribArray(aPos); gl.enableVertexAttribArray(aCol);
  gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 28, 0);
  gl.vertexAttribPointer(aCol, 4, gl.FLOAT, false, 28, 12);
  gl.drawArrays(mode, 0, verts.length / 7);
}
function seg(out, a, b, c) { out.push(a[0], a[1], a[2], ...c, b[0], b[1], b[2], ...c); }

// --- the surfaces: a square patch around the scene's centre on each plane, with a 0.5 m grid ---
const surfaceTris = [], surfaceLines = [];
for (const s of M.surfaces) {
  const n = norm(s.normal), o = add(centre, n, s.offset - dot(n, centre));
  const a = norm(Math.abs(n[2]) < 0.9 ? cross([0, 0, 1], n) : cross([1, 0, 0], n)), b = cross(n, a);
  const h = 0.75 * extent, corner = (u, v) => add(add(o, a, u), b, v), fill = [0.55, 0.6, 0.68, 0.28];
  const c00 = corner(-h, -h), c10 = corner(h, -h), c11 = corner(h, h), c01 = corner(-h, h);
  for (const v of [c00, c10, c11, c00, c11, c01]) surfaceTris.push(v[0], v[1], v[2], ...fill);
  for (let u = -Math.floor(h / 0.5) * 0.5; u <= h; u += 0.5) {
    seg(surfaceLines, corner(u, -h), corner(u, h), [0.45, 0.5, 0.58, 0.5]);
    seg(surfaceLines, corner(-h, u), corner(h, u), [0.45, 0.5, 0.58, 0.5]);
  }
}

// --- the camera: orbit about the scene's centre ---
let azimuth = -0.9, elevation = 0.35, distance = 2.2 * extent;
function camera() {
  const w = canvas.width, h = canvas.height;
  const eye = [centre[0] + distance * Math.cos(elevation) * Math.cos(azimuth),
               centre[1] + distance * Math.cos(elevation) * Math.sin(azimuth),
               centre[2] + distance * Math.sin(elevation)];
  return mul(perspective(0.8, w / h, 0.01 * extent, 50 * extent), lookAt(eye, centre, [0, 0, 1]));
}
function screen(mvp, p) {  // a world point on the canvas, in pixels from its top left
  const x = mvp[0]*p[0] + mvp[4]*p[1] + mvp[8]*p[2] + mvp[12], y = mvp[1]*p[0] + mvp[5]*p[1] + mvp[9]*p[2] + mvp[13];
  const w = mvp[3]*p[0] + mvp[7]*p[1] + mvp[11]*p[2] + mvp[15];
  return [(x / w + 1) / 2 * canvas.width, (1 - y / w) / 2 * canvas.height];
}

// --- one frame ---
let frame = 0;
function render() {
  const mvp = camera();
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.96, 0.96, 0.95, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
  gl.uniformMatrix4fv(uMvp, false, new Float32Array(mvp));
  draw(gl.TRIANGLES, surfaceTris); draw(gl.LINES, surfaceLines);
  const lines = [];
  if (D.ref) for (let i = 1; i <= frame; i++) {
    const a = [D.ref[3*i-3], D.ref[3*i-2], D.ref[3*i-1]], b = [D.ref[3*i], D.ref[3*i+1], D.ref[3*i+2]];
    if (a.concat(b).every(isFinite)) seg(lines, a, b, [0.2, 0.65, 0.3, 0.9]);
  }
  for (let i = 1; i <= frame; i++) { const a = P(i - 1), b = P(i); if (a.concat(b).every(isFinite)) seg(lines, a, b, [0.1, 0.1, 0.1, 1]); }
  for (const im of M.impacts) {  // a cross where each impact happened (red once it has)
    const c = im.t <= D.t[frame] ? [0.85, 0.1, 0.1, 1] : [0.85, 0.6, 0.6, 0.6], s = 0.6 * M.r;
    for (const d of [[s, 0, 0], [0, s, 0], [0, 0, s]]) seg(lines, add(im.p, d, -1), add(im.p, d, 1), c);
  }
  const p = P(frame), q = Q(frame);
  if (p.concat(q).every(isFinite)) {
    const ring = (u, v, col, rad, at) => { for (let k = 0; k < 48; k++) {
      const a0 = 2 * Math.PI * k / 48, a1 = 2 * Math.PI * (k + 1) / 48;
      const w0 = add(add(at, u, rad * Math.cos(a0)), v, rad * Math.sin(a0));
      const w1 = add(add(at, u, rad * Math.cos(a1)), v, rad * Math.sin(a1));
      seg(lines, w0, w1, col); } };
    const ex = rotate(q, [1, 0, 0]), ey = rotate(q, [0, 1, 0]), ez = rotate(q, [0, 0, 1]);
    ring(ex, ey, [0.3, 0.3, 0.8, 1], M.r, p); ring(ey, ez, [0.3, 0.3, 0.8, 1], M.r, p); ring(ez, ex, [0.3, 0.3, 0.8, 1], M.r, p);
    for (const [sx, sy] of [[1, 1], [-1, 1], [-1, -1], [1, -1]]) {  // quad-X arms and rotors
      const hub = add(add(p, ex, sx * M.arm / Math.SQRT2), ey, sy * M.arm / Math.SQRT2);
      seg(lines, p, hub, [0.2, 0.2, 0.2, 1]); ring(ex, ey, [0.9, 0.45, 0.1, 1], 0.35 * M.arm, hub);
    }
    seg(lines, p, add(p, ez, 1.4 * M.r), [0.1, 0.6, 0.1, 1]);  // thrust axis
  }
  for (let k = 0; k < M.arrows; k++) {
    const o = 6 * (frame * M.arrows + k), a = D.arrows.slice(o, o + 6);
    if (!a.every(isFinite) || Math.hypot(a[3], a[4], a[5]) === 0) continue;
    const from = [a[0], a[1], a[2]], to = add(from, [a[3], a[4], a[5]], forceScale);
    const c = M.kind === "space" ? (k % 2 ? [0.95, 0.5, 0.0, 1] : [0.1, 0.35, 0.95, 1]) : (k ? [0.95, 0.5, 0.0, 1] : [0.1, 0.35, 0.95, 1]);
    seg(lines, from, to, c);
    const d = norm([to[0]-from[0], to[1]-from[1], to[2]-from[2]]), side = norm(Math.abs(d[2]) < 0.9 ? cross(d, [0, 0, 1]) : cross(d, [1, 0, 0]));
    const head = 0.15 * Math.hypot(to[0]-from[0], to[1]-from[1], to[2]-from[2]);
    seg(lines, to, add(add(to, d, -head), side, 0.5 * head), c); seg(lines, to, add(add(to, d, -head), side, -0.5 * head), c);
  }
  draw(gl.LINES, lines);
  $("time").textContent = "t = " + D.t[frame].toFixed(3) + " s (frame " + (frame + 1) + " of " + F + ")";
  const row = D.values[frame];
  $("panel").innerHTML = M.columns.map((c, j) => "<tr><td>" + c + "</td><td>" +
    (row[j] === null ? "-" : typeof row[j] === "number" ? Number(row[j]).toPrecision(6) : row[j]) + "</td></tr>").join("");
  return mvp;
}

// --- controls ---
const slider = $("slider");
slider.max = String(F - 1);
slider.addEventListener("input", () => { frame = Number(slider.value); render(); });
let playing = false, last = 0;
function tick(now) {
  if (!playing) return;
  const dt = (now - last) / 1000; last = now;
  const target = D.t[frame] + dt * Number($("speed").value);
  while (frame < F - 1 && D.t[frame + 1] <= target) frame++;
  if (frame >= F - 1) { playing = false; $("play").textContent = "play"; }
  slider.value = String(frame); render();
  requestAnimationFrame(tick);
}
$("play").addEventListener("click", () => {
  playing = !playing; $("play").textContent = playing ? "pause" : "play";
  if (playing) { if (frame >= F - 1) frame = 0; last = performance.now(); requestAnimationFrame(tick); }
});
document.addEventListener("keydown", e => {
  if (e.key === " ") { $("play").click(); e.preventDefault(); }
  if (e.key === "ArrowRight" || e.key === "ArrowLeft") {
    frame = Math.max(0, Math.min(F - 1, frame + (e.key === "ArrowRight" ? 1 : -1))); slider.value = String(frame); render();
  }
});
let drag = null;
canvas.addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", e => { if (!drag) return;
  azimuth -= 0.01 * (e.clientX - drag[0]); elevation = Math.max(-1.5, Math.min(1.5, elevation + 0.01 * (e.clientY - drag[1])));
  drag = [e.clientX, e.clientY]; render(); });
canvas.addEventListener("wheel", e => { distance *= Math.exp(0.001 * e.deltaY); e.preventDefault(); render(); }, {passive: false});
function resize() {
  const r = canvas.getBoundingClientRect();
  if (r.width > 0 && r.height > 0) { canvas.width = Math.round(r.width); canvas.height = Math.round(r.height); }
  render();
}
window.addEventListener("resize", resize);

$("title").textContent = M.name + " (" + M.kind + ", " + F + " frames" + (M.stride > 1 ? ": every " + M.stride + "th output row" : "") + ")";
$("legend").innerHTML = "<div><span style='background:#1a59f2'></span>normal force <span style='background:#f28000'></span>friction force</div>" +
  "<div>arrows: 1 N = " + (forceScale * 100).toPrecision(3) + " cm</div><div><span style='background:#222'></span>path " +
  (M.has_reference ? "<span style='background:#33a64d'></span>reference" : "") + "</div>";
$("impacts").innerHTML = M.impacts.length ? M.impacts.map(i => "t = " + i.t.toFixed(4) + " s " + i.kind).join("<br>") : "none";
resize();

// --- the self-check (#probe) ---
if (location.hash.indexOf("probe") >= 0) {
  const count = () => { const w = canvas.width, h = canvas.height, px = new Uint8Array(4 * w * h);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px); return px; };
  slider.value = "0"; slider.dispatchEvent(new Event("input"));
  const mvp = camera(), first = count(), at0 = screen(mvp, P(0));
  let drawn = 0; for (let i = 0; i < first.length; i += 4) if (Math.abs(first[i] - 245) > 8 || Math.abs(first[i + 2] - 242) > 8) drawn++;
  slider.value = String(F - 1); slider.dispatchEvent(new Event("input"));
  const second = count(), at1 = screen(camera(), P(F - 1));
  let changed = 0; for (let i = 0; i < first.length; i += 4) if (first[i] !== second[i] || first[i + 1] !== second[i + 1]) changed++;
  $("probe").textContent = JSON.stringify({drawn: drawn, pixels: first.length / 4, changed: changed, vehicle_first: at0,
    vehicle_last: at1, frame: frame, frames: F, errors: errors});
}
</script></body></html>
"""

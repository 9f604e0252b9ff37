// shapeprint 3D viewer: raw WebGL 1 (no library), with a 2-D canvas fallback that draws
// the same shape with the painter's algorithm. Two views share one camera and, by
// default, one colour scale. The colour map is the one of src/render/mod.rs (COLORMAP).
var SPViewer = (function () {
  "use strict";
  var STOPS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
    [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];
  var BASE = [196, 178, 150];
  var LIGHT = (function () { var l = [-0.3, 0.4, 1.0], n = Math.hypot(l[0], l[1], l[2]); return [l[0] / n, l[1] / n, l[2] / n]; })();

  function cmap(t) {
    if (!(t >= 0)) t = 0; if (t > 1) t = 1;
    var x = t * (STOPS.length - 1), i = Math.min(Math.floor(x), STOPS.length - 2), f = x - i;
    var a = STOPS[i], b = STOPS[i + 1];
    return [Math.round(a[0] + f * (b[0] - a[0])), Math.round(a[1] + f * (b[1] - a[1])), Math.round(a[2] + f * (b[2] - a[2]))];
  }

  function b64(s) {
    var bin = atob(s), u = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) u[i] = bin.charCodeAt(i);
    return u;
  }

  // Decode one mesh of the page data: positions centred and scaled into the unit ball.
  function decode(m) {
    var n = m.n, p = b64(m.pos), dv = new DataView(p.buffer), pos = new Float32Array(3 * n);
    var c = [0, 0, 0], k, i;
    for (i = 0; i < n; i++) for (k = 0; k < 3; k++) {
      pos[3 * i + k] = m.lo[k] + dv.getUint16(6 * i + 2 * k, true) / 65535 * (m.hi[k] - m.lo[k]);
    }
    for (k = 0; k < 3; k++) c[k] = (m.lo[k] + m.hi[k]) / 2;
    var r = 1e-30;
    for (i = 0; i < n; i++) {
      var d = 0;
      for (k = 0; k < 3; k++) { pos[3 * i + k] -= c[k]; d += pos[3 * i + k] * pos[3 * i + k]; }
      r = Math.max(r, Math.sqrt(d));
    }
    for (i = 0; i < 3 * n; i++) pos[i] /= r;
    var ib = b64(m.idx), idx = m.wide ? new Uint32Array(ib.buffer) : new Uint16Array(ib.buffer);
    var nrm = new Float32Array(3 * n);
    for (var f = 0; f < m.faces; f++) {
      var a = idx[3 * f], b = idx[3 * f + 1], cc = idx[3 * f + 2];
      var ux = pos[3 * b] - pos[3 * a], uy = pos[3 * b + 1] - pos[3 * a + 1], uz = pos[3 * b + 2] - pos[3 * a + 2];
      var vx = pos[3 * cc] - pos[3 * a], vy = pos[3 * cc + 1] - pos[3 * a + 1], vz = pos[3 * cc + 2] - pos[3 * a + 2];
      var nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      [a, b, cc].forEach(function (v) { nrm[3 * v] += nx; nrm[3 * v + 1] += ny; nrm[3 * v + 2] += nz; });
    }
    var fields = m.fields.map(function (fd) {
      var q = b64(fd.q), vals = new Float32Array(n);
      for (var j = 0; j < n; j++) vals[j] = fd.min + q[j] / 255 * (fd.max - fd.min);
      return { group: fd.group, label: fd.label, min: fd.min, max: fd.max, vals: vals };
    });
    return { name: m.name, n: n, pos: pos, idx: idx, faces: m.faces, wide: m.wide, nrm: nrm, fields: fields, original: m.original };
  }

  function matMul(a, b) { // 4x4 column-major
    var o = new Float32Array(16);
    for (var i = 0; i < 4; i++) for (var j = 0; j < 4; j++) {
      var s = 0; for (var k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k]; o[i * 4 + j] = s;
    }
    return o;
  }
  // Rotation of the camera (pitch about x after yaw about y), column-major 4x4.
  function rotation(cam) {
    var cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw), cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    var ry = new Float32Array([cy, 0, -sy, 0, 0, 1, 0, 0, sy, 0, cy, 0, 0, 0, 0, 1]);
    var rx = new Float32Array([1, 0, 0, 0, 0, cp, sp, 0, 0, -sp, cp, 0, 0, 0, 0, 1]);
    return matMul(rx, ry);
  }
  function projection(aspect, dist) {
    var f = 1 / Math.tan(0.3), near = Math.max(0.05, dist - 2), far = dist + 2;
    var p = new Float32Array(16);
    p[0] = f / aspect; p[5] = f; p[10] = (far + near) / (near - far); p[11] = -1; p[14] = 2 * far * near / (near - far);
    var t = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -dist, 1]);
    return matMul(p, t);
  }

  // ---- WebGL renderer --------------------------------------------------------------
  var VS = "attribute vec3 aPos; attribute vec3 aNrm; attribute float aVal;" +
    "uniform mat4 uMVP; uniform mat4 uRot; uniform float uPoint;" +
    "varying float vVal; varying vec3 vN;" +
    "void main() { gl_Position = uMVP * vec4(aPos, 1.0); vN = (uRot * vec4(aNrm, 0.0)).xyz; vVal = aVal; gl_PointSize = uPoint; }";
  var FS = "precision mediump float; uniform sampler2D uMap; uniform vec2 uRange; uniform float uHas;" +
    "uniform vec3 uBase; uniform vec3 uLight; varying float vVal; varying vec3 vN;" +
    "void main() { float t = clamp((vVal - uRange.x) / max(uRange.y - uRange.x, 1e-30), 0.0, 1.0);" +
    " vec3 c = uHas > 0.5 ? texture2D(uMap, vec2(t * 255.0 / 256.0 + 0.5 / 256.0, 0.5)).rgb : uBase;" +
    " float l = length(vN); float s = l > 1e-12 ? 0.35 + 0.65 * abs(dot(vN / l, uLight)) : 0.85;" +
    " gl_FragColor = vec4(c * s, 1.0); }";

  function GL(canvas) {
    var gl = null;
    try { gl = canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true }) || canvas.getContext("experimental-webgl", { preserveDrawingBuffer: true }); } catch (e) { gl = null; }
    if (!gl) return null;
    var uint = gl.getExtension("OES_element_index_uint");
    function sh(type, src) {
      var s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
      return s;
    }
    var prog = gl.createProgram();
    gl.attachShader(prog, sh(gl.VERTEX_SHADER, VS)); gl.attachShader(prog, sh(gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(prog));
    gl.useProgram(prog);
    var loc = {};
    ["aPos", "aNrm", "aVal"].forEach(function (a) { loc[a] = gl.getAttribLocation(prog, a); });
    ["uMVP", "uRot", "uPoint", "uMap", "uRange", "uHas", "uBase", "uLight"].forEach(function (u) { loc[u] = gl.getUniformLocation(prog, u); });
    var tex = gl.createTexture(), px = new Uint8Array(256 * 4);
    for (var i = 0; i < 256; i++) { var c = cmap(i / 255); px[4 * i] = c[0]; px[4 * i + 1] = c[1]; px[4 * i + 2] = c[2]; px[4 * i + 3] = 255; }
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, 256, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE, px);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.enable(gl.DEPTH_TEST);
    var bufs = { pos: gl.createBuffer(), nrm: gl.createBuffer(), val: gl.createBuffer(), idx: gl.createBuffer() };
    var mesh = null;
    return {
      kind: "webgl",
      setMesh: function (m) {
        if (m === mesh) return;
        mesh = m;
        if (!m) return;
        gl.bindBuffer(gl.ARRAY_BUFFER, bufs.pos); gl.bufferData(gl.ARRAY_BUFFER, m.pos, gl.STATIC_DRAW);
        gl.bindBuffer(gl.ARRAY_BUFFER, bufs.nrm); gl.bufferData(gl.ARRAY_BUFFER, m.nrm, gl.STATIC_DRAW);
        if (m.faces > 0) {
          if (m.wide && !uint) throw new Error("mesh needs 32-bit indices (OES_element_index_uint missing)");
          gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, bufs.idx); gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, m.idx, gl.STATIC_DRAW);
        }
      },
      draw: function (cam, vals, range) {
        var w = canvas.width, h = canvas.height;
        gl.viewport(0, 0, w, h);
        gl.clearColor(1, 1, 1, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
        if (!mesh) return 0;
        var rot = rotation(cam), mvp = matMul(projection(w / h, cam.dist), rot);
        gl.uniformMatrix4fv(loc.uMVP, false, mvp); gl.uniformMatrix4fv(loc.uRot, false, rot);
        gl.uniform1f(loc.uPoint, mesh.faces > 0 ? 1 : 3);
        gl.uniform3f(loc.uBase, BASE[0] / 255, BASE[1] / 255, BASE[2] / 255);
        gl.uniform3f(loc.uLight, LIGHT[0], LIGHT[1], LIGHT[2]);
        gl.uniform1i(loc.uMap, 0); gl.activeTexture(gl.TEXTURE0); gl.bindTexture(gl.TEXTURE_2D, tex);
        gl.uniform1f(loc.uHas, vals ? 1 : 0);
        gl.uniform2f(loc.uRange, range ? range[0] : 0, range ? range[1] : 1);
        gl.bindBuffer(gl.ARRAY_BUFFER, bufs.val);
        gl.bufferData(gl.ARRAY_BUFFER, vals || new Float32Array(mesh.n), gl.DYNAMIC_DRAW);
        gl.enableVertexAttribArray(loc.aVal); gl.vertexAttribPointer(loc.aVal, 1, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, bufs.pos);
        gl.enableVertexAttribArray(loc.aPos); gl.vertexAttribPointer(loc.aPos, 3, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, bufs.nrm);
        gl.enableVertexAttribArray(loc.aNrm); gl.vertexAttribPointer(loc.aNrm, 3, gl.FLOAT, false, 0, 0);
        if (mesh.faces > 0) {
          gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, bufs.idx);
          gl.drawElements(gl.TRIANGLES, 3 * mesh.faces, mesh.wide ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT, 0);
        } else {
          gl.drawArrays(gl.POINTS, 0, mesh.n);
        }
        var err = gl.getError();
        if (err !== gl.NO_ERROR) throw new Error("WebGL error " + err);
        return mesh.faces > 0 ? mesh.faces : mesh.n;
      }
    };
  }

  // ---- 2-D canvas fallback: painter's algorithm ------------------------------------
  function Canvas2D(canvas) {
    var ctx = canvas.getContext("2d");
    if (!ctx) return null;
    var mesh = null;
    return {
      kind: "canvas2d",
      setMesh: function (m) { mesh = m; },
      draw: function (cam, vals, range) {
        var w = canvas.width, h = canvas.height;
        ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
        if (!mesh) return 0;
        var rot = rotation(cam), n = mesh.n, sx = new Float32Array(n), sy = new Float32Array(n), sz = new Float32Array(n);
        var f = 1 / Math.tan(0.3), scale = Math.min(w, h) / 2;
        for (var i = 0; i < n; i++) {
          var x = mesh.pos[3 * i], y = mesh.pos[3 * i + 1], z = mesh.pos[3 * i + 2];
          var rx = rot[0] * x + rot[4] * y + rot[8] * z, ry = rot[1] * x + rot[5] * y + rot[9] * z, rz = rot[2] * x + rot[6] * y + rot[10] * z;
          var depth = cam.dist - rz;
          sx[i] = w / 2 + rx * f / depth * scale; sy[i] = h / 2 - ry * f / depth * scale; sz[i] = rz;
        }
        var lo = range ? range[0] : 0, span = range ? Math.max(range[1] - range[0], 1e-30) : 1;
        function colour(t, s) {
          var c = vals ? cmap(t) : BASE;
          return "rgb(" + Math.round(c[0] * s) + "," + Math.round(c[1] * s) + "," + Math.round(c[2] * s) + ")";
        }
        if (mesh.faces === 0) {
          var order = Array.from({ length: n }, function (_, k) { return k; }).sort(function (a, b) { return sz[a] - sz[b]; });
          order.forEach(function (k) { ctx.fillStyle = colour(vals ? (vals[k] - lo) / span : 0, 0.85); ctx.fillRect(sx[k] - 1.5, sy[k] - 1.5, 3, 3); });
          return n;
        }
        var m = mesh.faces, idx = mesh.idx, fo = new Array(m);
        for (var t = 0; t < m; t++) fo[t] = t;
        var fz = new Float32Array(m);
        for (t = 0; t < m; t++) fz[t] = sz[idx[3 * t]] + sz[idx[3 * t + 1]] + sz[idx[3 * t + 2]];
        fo.sort(function (a, b) { return fz[a] - fz[b]; }); // far first
        for (var q = 0; q < m; q++) {
          t = fo[q];
          var a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
          // Face normal in view space for the shading.
          var ax = mesh.pos[3 * a], ay = mesh.pos[3 * a + 1], az = mesh.pos[3 * a + 2];
          var ux = mesh.pos[3 * b] - ax, uy = mesh.pos[3 * b + 1] - ay, uz = mesh.pos[3 * b + 2] - az;
          var vx = mesh.pos[3 * c] - ax, vy = mesh.pos[3 * c + 1] - ay, vz = mesh.pos[3 * c + 2] - az;
          var nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
          var wx = rot[0] * nx + rot[4] * ny + rot[8] * nz, wy = rot[1] * nx + rot[5] * ny + rot[9] * nz, wz = rot[2] * nx + rot[6] * ny + rot[10] * nz;
          var l = Math.hypot(wx, wy, wz), s = l > 0 ? 0.35 + 0.65 * Math.abs((wx * LIGHT[0] + wy * LIGHT[1] + wz * LIGHT[2]) / l) : 0.85;
          var tv = vals ? ((vals[a] + vals[b] + vals[c]) / 3 - lo) / span : 0;
          ctx.fillStyle = colour(tv, s); ctx.strokeStyle = ctx.fillStyle; ctx.lineWidth = 0.6;
          ctx.beginPath(); ctx.moveTo(sx[a], sy[a]); ctx.lineTo(sx[b], sy[b]); ctx.lineTo(sx[c], sy[c]); ctx.closePath();
          ctx.fill(); ctx.stroke();
        }
        return m;
      }
    };
  }

  // ---- the two linked views ----------------------------------------------------------
  function init(ui, meshData, opts) {
    opts = opts || {};
    var cache = {};
    function mesh(i) { if (i == null || !meshData[i]) return null; if (!cache[i]) cache[i] = decode(meshData[i]); return cache[i]; }
    var cam = { yaw: 0, pitch: 0, dist: 3.2 };
    var renderer = null, notice = null;
    function make(canvas) {
      var r = null;
      if (!opts.forceFallback) {
        try { r = GL(canvas); } catch (e) { notice = "WebGL failed (" + e.message + ")"; r = null; }
      }
      if (!r) {
        r = Canvas2D(canvas);
        if (!notice) notice = opts.forceFallback ? "2-D canvas fallback forced (fallback=1)" : "WebGL is not available";
      }
      return r;
    }
    var va = make(ui.canvasA), vb = make(ui.canvasB);
    renderer = va ? va.kind : "none";
    if (renderer !== "webgl" && ui.note) {
      ui.note.hidden = false;
      ui.note.textContent = "Fallback: " + notice + "; drawing with the 2-D canvas (painter's algorithm, flat shading).";
    }
    var state = { a: null, b: null, group: null, index: 0, triangles: 0 };
    function groups() {
      var m = mesh(state.a), out = [];
      if (!m) return out;
      m.fields.forEach(function (f) { if (out.indexOf(f.group) < 0) out.push(f.group); });
      return out;
    }
    function members(m, g) { return m ? m.fields.filter(function (f) { return f.group === g; }) : []; }
    // Member i of group g: every shape of a page has the same fields in the same order
    // (labels can differ: an HKS time depends on the shape's spectrum).
    function fieldOf(m, g, i) {
      return m ? members(m, g)[i] || null : null;
    }
    function fillSelect() {
      var gs = groups();
      ui.fieldSelect.innerHTML = "";
      var none = document.createElement("option"); none.value = ""; none.textContent = "(none: shape only)"; ui.fieldSelect.appendChild(none);
      gs.forEach(function (g) { var o = document.createElement("option"); o.value = g; o.textContent = g; ui.fieldSelect.appendChild(o); });
      if (state.group != null && gs.indexOf(state.group) < 0) state.group = gs.length ? gs[0] : null;
      ui.fieldSelect.value = state.group || "";
    }
    function drawColorbar(range) {
      var c = ui.colorbar, ctx = c.getContext("2d");
      for (var x = 0; x < c.width; x++) { var col = cmap(x / (c.width - 1)); ctx.fillStyle = "rgb(" + col.join(",") + ")"; ctx.fillRect(x, 0, 1, c.height); }
      ui.lo.textContent = range ? range[0].toPrecision(4) : ""; ui.hi.textContent = range ? range[1].toPrecision(4) : "";
      c.style.visibility = range ? "visible" : "hidden";
    }
    function redraw() {
      var ma = mesh(state.a), mb = mesh(state.b), g = state.group;
      var fa = g ? fieldOf(ma, g, state.index) : null, fb = g ? fieldOf(mb, g, state.index) : null;
      var ra = fa ? [fa.min, fa.max] : null, rb = fb ? [fb.min, fb.max] : null;
      if (ui.shared.checked && ra && rb) { ra = [Math.min(ra[0], rb[0]), Math.max(ra[1], rb[1])]; rb = ra; }
      var tri = 0;
      if (va) { va.setMesh(ma); tri += va.draw(cam, fa ? fa.vals : null, ra); }
      if (vb) { vb.setMesh(mb); tri += vb.draw(cam, fb ? fb.vals : null, rb); }
      state.triangles = tri;
      drawColorbar(ra);
      var mem = g ? members(ma, g) : [];
      ui.slider.max = Math.max(0, mem.length - 1); ui.slider.value = state.index; ui.slider.disabled = mem.length < 2;
      ui.label.textContent = fa ? fa.label + " (" + (state.index + 1) + "/" + mem.length + ")" : "";
      function cap(m, f) { return m ? m.name + " — " + m.n + " of " + m.original + " vertices" + (f ? "; " + f.label : "") : "(choose a retrieved shape)"; }
      ui.capA.textContent = cap(ma, fa); ui.capB.textContent = cap(mb, fb);
      if (ui.figB) ui.figB.style.display = state.b == null ? "none" : "";
    }
    ui.fieldSelect.addEventListener("change", function () { state.group = ui.fieldSelect.value || null; state.index = 0; redraw(); });
    ui.slider.addEventListener("input", function () { state.index = +ui.slider.value; redraw(); });
    ui.shared.addEventListener("change", redraw);
    [ui.canvasA, ui.canvasB].forEach(function (c) {
      var drag = null;
      c.addEventListener("pointerdown", function (e) { drag = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); });
      c.addEventListener("pointermove", function (e) {
        if (!drag) return;
        cam.yaw += (e.clientX - drag[0]) * 0.01; cam.pitch = Math.max(-1.55, Math.min(1.55, cam.pitch + (e.clientY - drag[1]) * 0.01));
        drag = [e.clientX, e.clientY]; redraw();
      });
      c.addEventListener("pointerup", function () { drag = null; });
      c.addEventListener("wheel", function (e) { e.preventDefault(); cam.dist = Math.max(1.3, Math.min(12, cam.dist * Math.exp(e.deltaY * 0.001))); redraw(); }, { passive: false });
    });
    return {
      renderer: renderer,
      show: function (a, b) { state.a = a; state.b = b; fillSelect(); if (state.index >= members(mesh(a), state.group).length) state.index = 0; redraw(); },
      setField: function (g, i) { state.group = g; state.index = i || 0; fillSelect(); var n = members(mesh(state.a), state.group).length; if (state.index >= n) state.index = Math.max(0, n - 1); redraw(); },
      triangles: function () { return state.triangles; },
      state: state
    };
  }

  return { init: init, cmap: cmap, decode: decode };
})();

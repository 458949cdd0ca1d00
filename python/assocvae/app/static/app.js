// The assocvae demonstration page: draw a letter, the server derives the arm motion, the page
// shows the 28x28 input, the pen path and the arm in 3D (a small orthographic projection on a
// 2-D canvas), the joint angles, and the CEM completion of an occluded input.
// No third-party code. State and a few helpers are on window.assocvae for the end-to-end test.
"use strict";
(() => {
  const EXPORT_SIDE = 128;      // side of the PNG sent to the server (px; preprocessing cost grows with it)
  const PEN_WIDTH = 9;          // stroke width on the drawing canvas (CSS px)
  const SIDE = 28;
  const JOINT_COLORS = ["#1565c0", "#2e7d32", "#c62828", "#6a1b9a", "#ef6c00", "#00838f", "#5d4037"];
  const FIG6 = [3, 8, 13, 18];  // iterations shown in the paper's Figure 6 (highlighted)

  const $ = (id) => document.getElementById(id);
  const state = {
    info: null, strokes: [], current: null, png: null,
    motion: null, completion: null, mask: null, rect: null,
    seq: 0, completionSeq: 0, drawCount: 0, completionCount: 0, lastError: null,
    // camera of each 3-D view; the pen view starts face-on to the writing plane from below (z < 0), where
    // the letter reads as drawn (the plane's mapping (u, v) -> (-v, -u) mirrors it seen from above)
    view: { arm: { yaw: -2.2, pitch: 0.55, zoom: 1.0 }, pen: { yaw: Math.PI / 2, pitch: -Math.PI / 2, zoom: 1.0 } },
    anim: { t0: performance.now(), playing: true },
    timings: [],
  };
  window.assocvae = state;

  // ------------------------------------------------------------------ canvas helpers
  function setup(canvas) {
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.width, h = canvas.height;
    canvas.style.width = w + "px";
    canvas.style.height = h + "px";
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { canvas, ctx, w, h };
  }
  const pad = setup($("pad"));
  const armView = setup($("arm"));
  const penView = setup($("pen"));
  const jointsView = setup($("joints"));
  const inputCanvas = $("input");
  inputCanvas.width = SIDE;
  inputCanvas.height = SIDE;
  const inputCtx = inputCanvas.getContext("2d");

  function setStatus(text, error = false) {
    const el = $("status");
    el.textContent = text;
    el.classList.toggle("error", error);
  }

  // pointer position in the canvas's CSS pixels
  function localPoint(canvas, e) {
    const r = canvas.getBoundingClientRect();
    return [e.clientX - r.left, e.clientY - r.top];
  }

  // ------------------------------------------------------------------ drawing
  function drawStrokes(ctx, strokes, scale, width) {
    ctx.strokeStyle = "#000";
    ctx.fillStyle = "#000";
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    ctx.lineWidth = width * scale;
    for (const s of strokes) {
      if (s.length === 1) {
        ctx.beginPath();
        ctx.arc(s[0][0] * scale, s[0][1] * scale, width * scale / 2, 0, 2 * Math.PI);
        ctx.fill();
        continue;
      }
      ctx.beginPath();
      ctx.moveTo(s[0][0] * scale, s[0][1] * scale);
      for (let i = 1; i < s.length; i++) ctx.lineTo(s[i][0] * scale, s[i][1] * scale);
      ctx.stroke();
    }
  }

  function renderPad() {
    const { ctx, w, h } = pad;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    const all = state.current ? state.strokes.concat([state.current]) : state.strokes;
    drawStrokes(ctx, all, 1, PEN_WIDTH);
  }

  function exportPng() {
    const c = document.createElement("canvas");
    c.width = EXPORT_SIDE;
    c.height = EXPORT_SIDE;
    const ctx = c.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, EXPORT_SIDE, EXPORT_SIDE);
    drawStrokes(ctx, state.strokes, EXPORT_SIDE / pad.w, PEN_WIDTH);
    return new Promise((resolve) => c.toBlob(resolve, "image/png"));
  }

  const padEl = $("pad");
  padEl.addEventListener("pointerdown", (e) => {
    if (e.button !== 0 && e.pointerType === "mouse") return;
    padEl.setPointerCapture(e.pointerId);
    const [x, y] = localPoint(padEl, e);
    state.current = [[x, y]];
    renderPad();
    e.preventDefault();
  });
  padEl.addEventListener("pointermove", (e) => {
    if (!state.current) return;
    const events = e.getCoalescedEvents ? e.getCoalescedEvents() : [e];
    for (const ev of (events.length ? events : [e])) {
      const [x, y] = localPoint(padEl, ev);
      state.current.push([x, y]);
    }
    renderPad();
  });
  function endStroke(e) {
    if (!state.current) return;
    state.strokes.push(state.current);
    state.current = null;
    renderPad();
    update("stroke");
  }
  padEl.addEventListener("pointerup", endStroke);
  padEl.addEventListener("pointercancel", endStroke);

  $("undo").addEventListener("click", () => {
    state.strokes.pop();
    renderPad();
    update("undo");
  });
  $("clear").addEventListener("click", () => {
    state.strokes = [];
    renderPad();
    update("clear");
  });

  // ------------------------------------------------------------------ requests
  async function api(url, options) {
    const t0 = performance.now();
    const resp = await fetch(url, options);
    let body;
    try {
      body = await resp.json();
    } catch (err) {
      body = { error: `HTTP ${resp.status}: the server's answer is not JSON` };
    }
    const roundTrip = performance.now() - t0;
    if (!resp.ok) {
      const err = new Error(body.error || `HTTP ${resp.status}`);
      err.status = resp.status;
      throw err;
    }
    body.roundTripMs = roundTrip;
    return body;
  }

  function clearResults() {
    state.motion = null;
    state.completion = null;
    state.png = null;
    for (const id of ["dl-joints", "dl-path", "dl-png"]) $(id).disabled = true;
    renderInput();
    renderCem();
  }

  async function update(reason) {
    const seq = ++state.seq;
    const mark = `update-${seq}`;
    performance.mark(mark);
    if (!state.strokes.length) {
      clearResults();
      setStatus(reason === "clear" ? "Cleared. Draw a letter." : "Draw something first.");
      return;
    }
    setStatus("deriving the motion ...");
    const png = await exportPng();
    if (seq !== state.seq) return;  // a newer stroke is on its way
    state.png = png;
    try {
      const motion = await api("/api/motion", { method: "POST", headers: { "Content-Type": "image/png" }, body: png });
      if (seq !== state.seq) return;
      state.motion = motion;
      state.completion = null;
      state.lastError = null;
      renderInput();
      renderViews();
      state.drawCount++;
      performance.measure(reason === "stroke" ? "stroke-to-path" : `${reason}-to-path`, mark);
      requestAnimationFrame(() => performance.measure(reason === "stroke" ? "stroke-to-frame" : `${reason}-to-frame`,
                                                      mark));
      restartAnimation();
      addTiming("image -> motion", motion);
      for (const id of ["dl-joints", "dl-path", "dl-png"]) $(id).disabled = false;
      setStatus(`motion derived: ${motion.q.length} steps, ${motion.duration_s.toFixed(2)} s` +
                (state.mask ? "; completing the hidden part ..." : ""));
      if (state.mask) complete();
    } catch (err) {
      if (seq !== state.seq) return;
      state.lastError = err.message;
      clearResults();
      setStatus(err.message, true);
    }
  }

  async function pngBase64(blob) {
    const buf = new Uint8Array(await blob.arrayBuffer());
    let s = "";
    for (let i = 0; i < buf.length; i += 0x8000) s += String.fromCharCode.apply(null, buf.subarray(i, i + 0x8000));
    return btoa(s);
  }

  function maskRows() {
    const rows = [];
    for (let r = 0; r < SIDE; r++) rows.push(Array.from(state.mask.subarray(r * SIDE, (r + 1) * SIDE)));
    return rows;
  }

  async function complete() {
    if (!state.png || !state.mask) return;
    const seq = ++state.completionSeq;
    const motionSeq = state.seq;
    const mark = `complete-${seq}`;
    performance.mark(mark);
    try {
      const body = JSON.stringify({ image: await pngBase64(state.png), mask: maskRows() });
      const res = await api("/api/complete", { method: "POST", headers: { "Content-Type": "application/json" }, body });
      if (seq !== state.completionSeq || motionSeq !== state.seq) return;
      state.completion = res;
      state.lastError = null;
      renderCem();
      renderViews();
      state.completionCount++;
      performance.measure("occlusion-to-completion", mark);
      restartAnimation();
      addTiming("image + mask -> completion", res);
      setStatus(`completed by CEM: ${res.iterations_run} iterations; the arm writes the completed letter`);
    } catch (err) {
      state.lastError = err.message;
      setStatus(err.message, true);
    }
  }

  // ------------------------------------------------------------------ the 28x28 input and the occlusion tool
  function putImage(ctx, pixels, mask) {
    const img = ctx.createImageData(SIDE, SIDE);
    for (let i = 0; i < SIDE * SIDE; i++) {
      const v = Math.round(255 * (1 - Math.min(1, Math.max(0, pixels[i]))));
      const hidden = mask && mask[i] === 0;
      img.data[4 * i] = hidden ? Math.round(v * 0.75 + 60) : v;
      img.data[4 * i + 1] = hidden ? Math.round(v * 0.75 + 20) : v;
      img.data[4 * i + 2] = hidden ? Math.round(v * 0.75) : v;
      img.data[4 * i + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
  }

  function renderInput() {
    if (!state.motion) {
      inputCtx.fillStyle = "#fff";
      inputCtx.fillRect(0, 0, SIDE, SIDE);
      if (state.mask) putImage(inputCtx, new Float32Array(SIDE * SIDE), state.mask);
      return;
    }
    putImage(inputCtx, state.motion.image, state.mask);
  }

  function rectMask(r0, c0, r1, c1) {
    const m = new Float32Array(SIDE * SIDE).fill(1);
    for (let r = Math.max(0, r0); r <= Math.min(SIDE - 1, r1); r++)
      for (let c = Math.max(0, c0); c <= Math.min(SIDE - 1, c1); c++) m[r * SIDE + c] = 0;
    return m;
  }

  function setMask(mask) {
    state.mask = mask;
    state.completion = null;
    renderInput();
    renderCem();
    renderViews();
    if (!mask) {
      setStatus(state.motion ? "occlusion removed" : "Draw a letter.");
      return;
    }
    if (!state.motion) {
      setStatus("Draw something first; the occlusion is applied to the next letter.");
      return;
    }
    setStatus("completing the hidden part ...");
    complete();
  }

  function cell(e) {
    const r = inputCanvas.getBoundingClientRect();
    const c = Math.floor((e.clientX - r.left) / r.width * SIDE);
    const row = Math.floor((e.clientY - r.top) / r.height * SIDE);
    return [Math.min(SIDE - 1, Math.max(0, row)), Math.min(SIDE - 1, Math.max(0, c))];
  }
  inputCanvas.addEventListener("pointerdown", (e) => {
    inputCanvas.setPointerCapture(e.pointerId);
    const [r, c] = cell(e);
    state.rect = [r, c, r, c];
    e.preventDefault();
  });
  inputCanvas.addEventListener("pointermove", (e) => {
    if (!state.rect) return;
    const [r, c] = cell(e);
    state.rect[2] = r;
    state.rect[3] = c;
    const [r0, c0, r1, c1] = state.rect;
    state.mask = rectMask(Math.min(r0, r1), Math.min(c0, c1), Math.max(r0, r1), Math.max(c0, c1));
    renderInput();
  });
  inputCanvas.addEventListener("pointerup", () => {
    if (!state.rect) return;
    const [r0, c0, r1, c1] = state.rect;
    state.rect = null;
    setMask(rectMask(Math.min(r0, r1), Math.min(c0, c1), Math.max(r0, r1), Math.max(c0, c1)));
  });
  for (const b of document.querySelectorAll("[data-quarter]")) {
    b.addEventListener("click", () => {
      const q = Number(b.dataset.quarter);
      const h = SIDE / 2, r0 = q >= 2 ? h : 0, c0 = q % 2 ? h : 0;
      setMask(rectMask(r0, c0, r0 + h - 1, c0 + h - 1));
    });
  }
  $("unhide").addEventListener("click", () => setMask(null));

  function renderCem() {
    const box = $("cem");
    box.textContent = "";
    const res = state.completion;
    $("cem-note").textContent = "";
    if (!res) {
      const p = document.createElement("p");
      p.className = "hint";
      p.textContent = state.mask ? "completing ..." : "Hide part of the input to see the hidden pixels completed.";
      box.appendChild(p);
      return;
    }
    const add = (label, pixels, mask, key) => {
      const f = document.createElement("figure");
      if (key) f.className = "key";
      const c = document.createElement("canvas");
      c.width = SIDE;
      c.height = SIDE;
      putImage(c.getContext("2d"), pixels, mask);
      const cap = document.createElement("figcaption");
      cap.textContent = label;
      f.append(c, cap);
      box.appendChild(f);
    };
    add("occluded", res.occluded, res.mask, false);
    res.iteration_images.forEach((img, i) => add(`it ${i + 1}`, img, null, FIG6.includes(i + 1)));
    add("recovered", res.recovered, null, false);
    const h = res.cost_history;
    $("cem-note").textContent = `${res.iterations_run} iterations x ${state.info ? state.info.cem_defaults.samples : "?"}` +
      ` samples; best cost ${h[0].toFixed(2)} -> ${h[h.length - 1].toFixed(2)}. Framed: the iterations of Figure 6.`;
  }

  // ------------------------------------------------------------------ 3-D views (orthographic projection)
  function rotation(cam) {
    const { yaw, pitch } = cam;
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    // world -> camera: Rz(yaw) then tilt by pitch about the camera's x axis; screen x = X, up = Z
    return (p) => {
      const x = cy * p[0] - sy * p[1], y = sy * p[0] + cy * p[1], z = p[2];
      return [x, cp * y - sp * z, sp * y + cp * z];
    };
  }

  function fitter(points, view, cam) {
    const rot = rotation(cam);
    const pr = points.map(rot);
    let x0 = Infinity, x1 = -Infinity, z0 = Infinity, z1 = -Infinity;
    for (const p of pr) {
      x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]);
      z0 = Math.min(z0, p[2]); z1 = Math.max(z1, p[2]);
    }
    const span = Math.max(x1 - x0, z1 - z0, 1e-6);
    const s = 0.85 * Math.min(view.w, view.h) / span * cam.zoom;
    const cx = (x0 + x1) / 2, cz = (z0 + z1) / 2;
    return (p) => {
      const q = rot(p);
      return [view.w / 2 + s * (q[0] - cx), view.h / 2 - s * (q[2] - cz), q[1]];
    };
  }

  function polyline(ctx, pts, project, color, width, count) {
    const n = count === undefined ? pts.length : Math.min(count, pts.length);
    if (n < 2) return;
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.beginPath();
    let p = project(pts[0]);
    ctx.moveTo(p[0], p[1]);
    for (let i = 1; i < n; i++) {
      p = project(pts[i]);
      ctx.lineTo(p[0], p[1]);
    }
    ctx.stroke();
  }

  function dot(ctx, p, r, color) {
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
    ctx.fill();
  }

  function axes(ctx, view, cam, length) {
    const rot = rotation(cam);
    const o = [36, view.h - 30];
    const names = ["x", "y", "z"], colors = ["#c62828", "#2e7d32", "#1565c0"];
    for (let k = 0; k < 3; k++) {
      const e = [0, 0, 0];
      e[k] = 1;
      const q = rot(e);
      ctx.strokeStyle = colors[k];
      ctx.fillStyle = colors[k];
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(o[0], o[1]);
      ctx.lineTo(o[0] + length * q[0], o[1] - length * q[2]);
      ctx.stroke();
      ctx.fillText(names[k], o[0] + (length + 6) * q[0] - 3, o[1] - (length + 6) * q[2] + 3);
    }
  }

  function shown() {
    return state.completion || state.motion;
  }

  function frameIndex(res) {
    const n = res.q.length;
    const stepMs = 1000 * res.dt;
    const hold = 600;  // ms at the end before the motion starts again
    const t = state.anim.playing ? performance.now() - state.anim.t0 : state.anim.frozen || 0;
    const cycle = n * stepMs + hold;
    return Math.min(n - 1, Math.floor((t % cycle) / stepMs));
  }

  function renderArm(k) {
    const { ctx, w, h } = armView;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    const res = shown();
    axes(ctx, armView, state.view.arm, 22);
    if (!res) {
      ctx.fillStyle = "#888";
      ctx.fillText("the arm appears when a letter is drawn", 20, 24);
      return;
    }
    const links = res.links;
    const all = [].concat(links[0], links[links.length - 1], res.path);
    const project = fitter(all, armView, state.view.arm);
    // table plane under the letter: a square around the path at the pen's height
    const z = res.path[0][2];
    let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
    for (const p of res.path) { x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]); y0 = Math.min(y0, p[1]); y1 = Math.max(y1, p[1]); }
    const m = 0.05;
    ctx.fillStyle = "rgba(120, 144, 156, 0.18)";
    ctx.beginPath();
    [[x0 - m, y0 - m], [x1 + m, y0 - m], [x1 + m, y1 + m], [x0 - m, y1 + m]].forEach((c, i) => {
      const p = project([c[0], c[1], z]);
      if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
    });
    ctx.fill();
    if (state.completion && state.motion) polyline(ctx, state.motion.path, project, "rgba(21,101,192,0.35)", 1.5);
    const color = state.completion ? "#e65100" : "#1565c0";
    polyline(ctx, res.path, project, color + "55", 1.5);
    polyline(ctx, res.path, project, color, 2.5, k + 1);
    const arm = links[k];
    polyline(ctx, arm, project, "#455a64", 5);
    for (const p of arm) dot(ctx, project(p), 3.5, "#263238");
    dot(ctx, project(res.path[k]), 4.5, "#d50000");
    ctx.fillStyle = "#333";
    ctx.fillText(`t = ${(k * res.dt).toFixed(2)} s of ${res.duration_s.toFixed(2)} s (real speed)`, 10, 16);
  }

  function renderPen(k) {
    const { ctx, w, h } = penView;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    axes(ctx, penView, state.view.pen, 22);
    const res = shown();
    if (!res) return;
    const paths = state.completion && state.motion ? [state.motion.path, res.path] : [res.path];
    const project = fitter([].concat(...paths), penView, state.view.pen);
    if (state.completion && state.motion) polyline(ctx, state.motion.path, project, "#1565c0", 2);
    const color = state.completion ? "#e65100" : "#1565c0";
    polyline(ctx, res.path, project, state.completion ? color : color + "66", 2);
    polyline(ctx, res.path, project, color, 3, k + 1);
    dot(ctx, project(res.path[0]), 4, "#2e7d32");
    dot(ctx, project(res.path[k]), 4.5, "#d50000");
    ctx.fillStyle = "#333";
    ctx.fillText("green: start; red: the pen now; drag to rotate, wheel to zoom", 10, 16);
    const c = state.view.pen;
    if (Math.abs(c.pitch + Math.PI / 2) < 1e-9 && Math.abs(c.yaw - Math.PI / 2) < 1e-9)
      ctx.fillText("seen from below the writing plane, where the letter reads as drawn", 10, 30);
  }

  function renderJoints(k) {
    const { ctx, w, h } = jointsView;
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, w, h);
    const res = shown();
    if (!res) return;
    const q = res.q, n = q.length, J = q[0].length;
    let lo = Infinity, hi = -Infinity;
    for (const row of q) for (const v of row) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    const padv = 0.05 * (hi - lo || 1);
    lo -= padv; hi += padv;
    const L = 44, R = 90, T = 10, B = 24;
    const X = (i) => L + (w - L - R) * i / (n - 1);
    const Y = (v) => T + (h - T - B) * (hi - v) / (hi - lo);
    ctx.strokeStyle = "#ddd";
    ctx.fillStyle = "#555";
    ctx.lineWidth = 1;
    for (let t = 0; t <= 4; t++) {
      const v = lo + (hi - lo) * t / 4;
      ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(w - R, Y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(2), 4, Y(v) + 3);
    }
    for (let t = 0; t <= 4; t++) {
      const i = (n - 1) * t / 4;
      ctx.fillText(`${(i * res.dt).toFixed(2)} s`, X(i) - 12, h - 8);
    }
    for (let j = 0; j < J; j++) {
      ctx.strokeStyle = JOINT_COLORS[j % JOINT_COLORS.length];
      ctx.lineWidth = 1.8;
      ctx.beginPath();
      for (let i = 0; i < n; i++) (i ? ctx.lineTo : ctx.moveTo).call(ctx, X(i), Y(q[i][j]));
      ctx.stroke();
      ctx.fillStyle = ctx.strokeStyle;
      const name = state.info ? state.info.joints[j] : `q${j}`;
      ctx.fillText(`q${j} ${name} ${q[k][j].toFixed(2)}`, w - R + 6, T + 12 + 16 * j);
    }
    ctx.strokeStyle = "#d50000";
    ctx.beginPath(); ctx.moveTo(X(k), T); ctx.lineTo(X(k), h - B); ctx.stroke();
    ctx.fillStyle = "#555";
    ctx.fillText("rad", 4, h - 8);
  }

  function renderViews() {
    const res = shown();
    const k = res ? frameIndex(res) : 0;
    renderArm(k);
    renderPen(k);
    renderJoints(k);
  }

  function restartAnimation() {
    state.anim.t0 = performance.now();
  }

  function tick() {
    if (shown() && state.anim.playing) renderViews();
    requestAnimationFrame(tick);
  }

  $("play").addEventListener("click", () => {
    const res = shown();
    if (state.anim.playing) {
      state.anim.frozen = performance.now() - state.anim.t0;
    } else {
      state.anim.t0 = performance.now() - (state.anim.frozen || 0);
    }
    state.anim.playing = !state.anim.playing;
    $("play").textContent = state.anim.playing ? "Pause" : "Play";
    if (res) renderViews();
  });

  for (const [el, cam] of [[$("arm"), state.view.arm], [$("pen"), state.view.pen]]) {
    let drag = null;
    el.addEventListener("pointerdown", (e) => {
      el.setPointerCapture(e.pointerId);
      drag = [e.clientX, e.clientY, cam.yaw, cam.pitch];
    });
    el.addEventListener("pointermove", (e) => {
      if (!drag) return;
      cam.yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
      cam.pitch = Math.max(-Math.PI / 2, Math.min(Math.PI / 2, drag[3] + (e.clientY - drag[1]) * 0.01));
      renderViews();
    });
    const stop = () => { drag = null; };
    el.addEventListener("pointerup", stop);
    el.addEventListener("pointercancel", stop);
    el.addEventListener("wheel", (e) => {
      e.preventDefault();
      cam.zoom = Math.max(0.2, Math.min(20, cam.zoom * Math.exp(-e.deltaY * 0.001)));
      renderViews();
    }, { passive: false });
  }

  // ------------------------------------------------------------------ timings and downloads
  function addTiming(kind, res) {
    state.timings.unshift({ kind, server: res.timings_ms, roundTrip: res.roundTripMs });
    state.timings.length = Math.min(state.timings.length, 6);
    const rows = state.timings.map((t) => {
      const stages = Object.entries(t.server).filter(([k]) => k !== "total")
        .map(([k, v]) => `${k} ${v.toFixed(2)}`).join(", ");
      return `<tr><td>${t.kind}</td><td class="num">${t.server.total.toFixed(2)} ms</td>` +
        `<td class="num">${t.roundTrip.toFixed(1)} ms</td><td>${stages}</td></tr>`;
    });
    $("timings").innerHTML = "<thead><tr><th>request</th><th>server</th><th>round trip</th><th>server stages (ms)</th>" +
      "</tr></thead><tbody>" + rows.join("") + "</tbody>";
  }

  function save(blob, name) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  async function csvFiles() {
    if (state.completion && state.mask) {
      const body = JSON.stringify({ image: await pngBase64(state.png), mask: maskRows() });
      return (await api("/api/complete?csv=true", { method: "POST", headers: { "Content-Type": "application/json" },
                                                  body })).csv;
    }
    return (await api("/api/motion?csv=true", { method: "POST", headers: { "Content-Type": "image/png" },
                                               body: state.png })).csv;
  }
  for (const [id, kind] of [["dl-joints", "joints"], ["dl-path", "path"]]) {
    $(id).addEventListener("click", async () => {
      if (!state.png) return;
      try {
        const files = await csvFiles();
        save(new Blob([files[kind]], { type: "text/csv" }), `letter_${kind}.csv`);
      } catch (err) {
        setStatus(err.message, true);
      }
    });
  }
  $("dl-png").addEventListener("click", () => { if (state.png) save(state.png, "letter.png"); });

  // for the end-to-end test: the PNG last sent, as base64
  state.pngBase64 = () => (state.png ? pngBase64(state.png) : Promise.resolve(null));

  // ------------------------------------------------------------------ start
  renderPad();
  renderInput();
  renderViews();
  api("/api/info").then((info) => {
    state.info = info;
    $("info").textContent = `model ${info.model || "(in memory)"}: latent ${info.latent_dim}, image encoder ` +
      `${info.image_hidden.join("-")}, motion ${info.n_steps} steps x ${info.joints.length} joints ` +
      `(${info.duration_s.toFixed(2)} s); API docs at /docs`;
  }).catch((err) => setStatus(`cannot reach the server: ${err.message}`, true));
  requestAnimationFrame(tick);
})();

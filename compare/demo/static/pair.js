// The live pair: the rasterizer beside the live marcher, in the same WebGL2
// context (live.js), at the same camera, size and light. The level-n mesh is
// drawn as 4^n instances of one tetrahedron's four faces, each instance an
// offset and a scale computed here from scenes/sierpinski.py's rule (child i of
// a tetrahedron is it halved about its corner i), with the constants and
// programs of /api/live/raster. Both draw the bare scene's planes into float
// targets, so one display draws both pictures and one pass compares their
// status on the GPU. The browser sweep times both over the levels and writes
// the JSON `python -m compare report --browser` reads.
"use strict";

const livePair = (() => {
  const $ = (id) => document.getElementById(id);
  const SVG = "http://www.w3.org/2000/svg";
  const SWEEP_LEVELS = Array.from({ length: 11 }, (_, n) => n);
  const SWEEP_ORBIT_DEGREES = 20; // the fixed orbit: the default eye turned this far about the target's vertical
  const METER_WINDOW_MS = 1000;
  const GPU_RESULT_POLLS = 200;
  const L = liveMarcher;
  const P = {
    sources: null, programs: null, vao: null, corners: null, instanceBuffer: null, level: null, count: 0,
    refusal: null, targets: null, frameMs: [], stamps: [], timer: null, sweep: null, sweepResult: null, stop: null,
  };

  // ------------------------------------------------------------------ instances (scenes/sierpinski.py)
  // Offset xyz and scale of each of level n's 4^n tetrahedra, in the order of sierpinski.tetrahedra(n): child i of
  // tetrahedron t (offset o, scale s) is tetrahedron 4t + i, with offset o + (s / 2) VERTICES[i] and scale s / 2.
  // Computed in float64; every value is a dyadic fraction, so its float32 is exact.
  function instances(n) {
    const corners = P.sources.tetrahedron.vertices;
    let offsets = new Float64Array(3);
    let scale = 1;
    for (let level = 0; level < n; level++) {
      const count = offsets.length / 3, next = new Float64Array(count * 12), half = scale / 2;
      for (let t = 0; t < count; t++) {
        for (let i = 0; i < 4; i++) {
          const at = (4 * t + i) * 3;
          for (let a = 0; a < 3; a++) next[at + a] = offsets[3 * t + a] + half * corners[i][a];
        }
      }
      offsets = next;
      scale = half;
    }
    const count = offsets.length / 3, data = new Float32Array(4 * count);
    for (let t = 0; t < count; t++) {
      data[4 * t] = offsets[3 * t]; data[4 * t + 1] = offsets[3 * t + 1]; data[4 * t + 2] = offsets[3 * t + 2];
      data[4 * t + 3] = scale;
    }
    return data;
  }

  // Why level n cannot be drawn here, or null: the page's cap (limits.LIVE_RASTER_MAX_BYTES) first.
  function refusalOf(n) {
    const limits = P.sources.limits;
    const bytes = 4 ** n * limits.bytes_per_instance;
    if (bytes > limits.max_bytes) {
      return `raster refuses n = ${n}: its ${(4 ** n).toLocaleString("en-US")} tetrahedra need ` +
        `${(bytes / 2 ** 20).toLocaleString("en-US")} MiB of instances, past the page's cap of ` +
        `${(limits.max_bytes / 2 ** 20).toLocaleString("en-US")} MiB (n <= ${limits.max_level}; ` +
        "compare/demo/limits.py LIVE_RASTER_MAX_BYTES); march needs no mesh";
    }
    return null;
  }

  // Upload level n's instances; the refusal (the page's cap, or what the browser would not allocate) or null.
  function useLevel(n) {
    if (P.level === n) return P.refusal;
    const gl = L.state.gl;
    P.level = n;
    P.count = 0;
    P.refusal = refusalOf(n);
    if (P.refusal) return P.refusal;
    let data;
    try {
      data = instances(n);
    } catch (error) {
      P.refusal = `raster refuses n = ${n}: this browser could not hold its instances (${error.message})`;
      return P.refusal;
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, P.instanceBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
    if (gl.getError() === gl.OUT_OF_MEMORY) {
      P.refusal = `raster refuses n = ${n}: WebGL refused its ${(data.byteLength / 2 ** 20).toFixed(0)} MiB instance ` +
        "buffer (OUT_OF_MEMORY)";
      return P.refusal;
    }
    P.count = data.length / 4;
    P.data = data;
    return null;
  }

  // ------------------------------------------------------------------ the raster pass
  // renderers/raster/common.py's clip_planes, cull_safe and view_projection (GL's depth, not reversed) in float64.
  function viewProjection(camera, size) {
    const { eye, target, fov } = camera;
    const clip = P.sources.clip;
    const distance = Math.hypot(...eye);
    const radius = clip.circumradius * clip.sphere_margin;
    const far = distance + radius;
    const near = Math.max(distance - radius, far * clip.near_floor);
    const u = L.uniforms(camera, size, { eps: 0, max_steps: 0 });
    const [f, r, up] = [u.u_forward, u.u_right, u.u_up];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const t = Math.tan(fov * Math.PI / 180 / 2), aspect = size[0] / size[1];
    const rows = [[...r, -dot(r, eye)], [...up, -dot(up, eye)], [...f.map((v) => -v), dot(f, eye)]];
    const p = [1 / (t * aspect), 1 / t, -(far + near) / (far - near), -2 * far * near / (far - near)];
    const m = [rows[0].map((v) => p[0] * v), rows[1].map((v) => p[1] * v),
               rows[2].map((v, j) => p[2] * v + (j === 3 ? p[3] : 0)), rows[2].map((v) => -v)];
    const hullNear = Math.min(...P.sources.tetrahedron.vertices.map((c) => dot(c.map((v, a) => v - eye[a]), f)));
    const columnMajor = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) columnMajor[4 * j + i] = m[i][j];
    return { matrix: columnMajor, cull: near <= hullNear * (1 - clip.cull_slack), uniforms: u };
  }

  // Level P.level's instances into `into` (its hit, normal and radiance planes and depth) at `camera`.
  function raster(into, camera) {
    const gl = L.state.gl;
    const [width, height] = into.size;
    const view = viewProjection(camera, into.size);
    gl.bindFramebuffer(gl.FRAMEBUFFER, into.fbo);
    gl.viewport(0, 0, width, height);
    gl.clearBufferfv(gl.COLOR, 0, [Infinity, 0, 0, 0]);
    gl.clearBufferfv(gl.COLOR, 1, [0, 0, 0, 0]);
    gl.clearBufferfv(gl.COLOR, 2, [0, 0, 0, 1]);
    gl.clearBufferfv(gl.DEPTH, 0, [1]);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    if (view.cull) { gl.enable(gl.CULL_FACE); gl.cullFace(gl.BACK); gl.frontFace(gl.CCW); }
    const program = P.programs.raster;
    gl.useProgram(program);
    gl.uniformMatrix4fv(gl.getUniformLocation(program, "u_view_projection"), false, view.matrix);
    for (const name of ["u_eye", "u_forward", "u_right", "u_up"]) {
      gl.uniform3f(gl.getUniformLocation(program, name), ...view.uniforms[name]);
    }
    gl.uniform1f(gl.getUniformLocation(program, "u_tan_half_fov"), view.uniforms.u_tan_half_fov);
    gl.uniform2i(gl.getUniformLocation(program, "u_size"), width, height);
    gl.bindVertexArray(P.vao);
    if (P.count) gl.drawArraysInstanced(gl.TRIANGLES, 0, 12, P.count);
    gl.bindVertexArray(null);
    gl.disable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    return view.cull;
  }

  function setUp() {
    const gl = L.state.gl, s = P.sources;
    P.programs = { raster: L.link(s.raster_vertex, s.raster_fragment), display: L.link(s.vertex, s.display),
                   diff: L.link(s.vertex, s.diff) };
    const corners = [], faces = [];
    s.tetrahedron.face_corners.forEach((face, k) => face.forEach((c) => { corners.push(...s.tetrahedron.vertices[c]); faces.push(k); }));
    P.vao = gl.createVertexArray();
    gl.bindVertexArray(P.vao);
    const program = P.programs.raster;
    const attribute = (name, data, size, divisor) => {
      const buffer = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      if (data) gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      const at = gl.getAttribLocation(program, name);
      gl.enableVertexAttribArray(at);
      gl.vertexAttribPointer(at, size, gl.FLOAT, false, 0, 0);
      gl.vertexAttribDivisor(at, divisor);
      return buffer;
    };
    attribute("in_corner", new Float32Array(corners), 3, 0);
    attribute("in_face", new Float32Array(faces), 1, 0);
    P.instanceBuffer = attribute("in_instance", null, 4, 1);
    gl.bindVertexArray(null);
    gl.bindBuffer(gl.ARRAY_BUFFER, null);
  }

  function resize() {
    L.freeTargets(P.targets);
    P.targets = L.makeTargets(...L.state.size, 3, true);
  }

  // ------------------------------------------------------------------ the live pair's frame
  const level = () => Number($("live-n").value);

  function drawPair(now) {
    const S = L.state;
    const refusal = useLevel(level());
    $("raster-error").textContent = refusal || "";
    let ms = null;
    if (!refusal) {
      const start = performance.now();
      const culled = raster(P.targets, S.camera);
      L.sync(P.targets);
      ms = performance.now() - start;
      $("raster-drew").textContent = `${(4 * P.count).toLocaleString("en-US")} triangles` +
        (culled ? " (back faces culled)" : "");
    } else {
      $("raster-drew").textContent = "nothing drawn";
    }
    L.display(P.programs.display, P.targets, "shaded");
    L.present($("raster-canvas"));
    if (ms !== null) {
      P.stamps.push(now);
      P.frameMs.push(ms);
    }
    while (P.stamps.length && now - P.stamps[0] > METER_WINDOW_MS) { P.stamps.shift(); P.frameMs.shift(); }
    const mean = P.frameMs.length ? P.frameMs.reduce((a, b) => a + b, 0) / P.frameMs.length : 0;
    $("raster-fps").textContent = refusal || !mean ? "- fps" : `${(1000 / mean).toFixed(1)} fps`;
    $("raster-ms").textContent = refusal || !mean ? "- ms" : `${mean.toFixed(1)} ms`;
    const diff = $("live-diff");
    diff.hidden = !$("pair-diff").checked;
    if (!diff.hidden) drawDiff();
    caption();
  }

  // The pair's status difference: the bare scene's march (the lit march's status counts its ground) and the raster.
  function drawDiff() {
    const S = L.state, gl = S.gl;
    if ($("live-scene").value === "lit") {
      const bare = S.programs.get(L.shaderQuery("bare"));
      if (!bare) { L.programsFor(L.shaderQuery("bare")).then(() => { S.redraw = true; }); return; }
      L.march(bare);
    }
    const program = P.programs.diff;
    L.sizeDrawingBuffer(P.targets.size);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, ...P.targets.size);
    gl.useProgram(program);
    [["u_march", S.targets], ["u_raster", P.targets]].forEach(([name, from], k) => {
      gl.activeTexture(gl.TEXTURE0 + k);
      gl.bindTexture(gl.TEXTURE_2D, from.textures[0]);
      gl.uniform1i(gl.getUniformLocation(program, name), k);
    });
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    L.present($("live-diff"));
  }

  // ------------------------------------------------------------------ judge the raster frame
  async function judgeRaster() {
    const S = L.state;
    const button = $("judge-raster");
    button.disabled = true;
    $("judge-status").textContent = "reading the raster frame back…";
    try {
      const refusal = useLevel(level());
      if (refusal) throw new Error(refusal);
      raster(P.targets, S.camera);
      const planes = L.readPlanes(["depth", "status", "normal_x", "normal_y", "normal_z"], P.targets);
      const count = planes.depth.length;
      const status = new Uint8Array(count), normal = new Float32Array(3 * count);
      for (let i = 0; i < count; i++) {
        status[i] = planes.status[i];
        normal[3 * i] = planes.normal_x[i]; normal[3 * i + 1] = planes.normal_y[i]; normal[3 * i + 2] = planes.normal_z[i];
      }
      const body = { n: level(), size: S.size, eye: S.camera.eye, target: S.camera.target, fov: S.camera.fov,
                     effects: null, tolerances: "raster", subpixel_bits: S.gl.getParameter(S.gl.SUBPIXEL_BITS),
                     planes: { depth: L.base64(planes.depth), status: L.base64(status), normal: L.base64(normal) } };
      $("judge-status").textContent = "judging the raster frame on the server…";
      const response = await fetch("/api/check", { method: "POST", headers: { "Content-Type": "application/json" },
                                                   body: JSON.stringify(body) });
      const answer = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
      if (!response.ok) throw new Error(answer.error);
      L.showVerdict(answer);
      $("verdict").dataset.tolerances = answer.tolerances;
      $("judge-status").textContent = "";
    } catch (error) {
      $("judge-status").textContent = `could not judge: ${error.message}`;
    } finally {
      button.disabled = false;
      S.redraw = true;
    }
  }

  // ------------------------------------------------------------------ the browser sweep
  const pause = () => new Promise((resolve) => setTimeout(resolve, 0));
  const median = (values) => { const v = [...values].sort((a, b) => a - b); const m = v.length >> 1;
                               return v.length % 2 ? v[m] : (v[m - 1] + v[m]) / 2; };

  class Stopped extends Error {}

  function orbitCamera(k, frames) {
    const d = L.state.config.defaults;
    const angle = (frames > 1 ? k / (frames - 1) : 0) * SWEEP_ORBIT_DEGREES * Math.PI / 180;
    const [x, y, z] = d.eye.map((v, i) => v - d.target[i]);
    const c = Math.cos(angle), s = Math.sin(angle);
    return { eye: [d.target[0] + c * x + s * z, d.target[1] + y, d.target[2] - s * x + c * z],
             target: [...d.target], fov: d.fov };
  }

  // One frame's time in ms: the GPU's (EXT_disjoint_timer_query_webgl2) or, without it, the wall time to the GPU
  // having finished it (one texel read back), a few frames at once where one is under the clock's resolution.
  async function timeFrame(draw, into, gpu) {
    const gl = L.state.gl;
    if (gpu) {
      for (let attempt = 0; attempt < 5; attempt++) {
        const query = gl.createQuery();
        gl.beginQuery(gpu.TIME_ELAPSED_EXT, query);
        draw();
        gl.endQuery(gpu.TIME_ELAPSED_EXT);
        let polls = 0;
        while (!gl.getQueryParameter(query, gl.QUERY_RESULT_AVAILABLE) && polls++ < GPU_RESULT_POLLS) await pause();
        const disjoint = gl.getParameter(gpu.GPU_DISJOINT_EXT);
        const ns = polls <= GPU_RESULT_POLLS ? gl.getQueryParameter(query, gl.QUERY_RESULT) : 0;
        gl.deleteQuery(query);
        if (!disjoint && ns > 0) return ns / 1e6;
      }
      throw new Error("the GPU timer gave no result for five tries");
    }
    for (let repeats = 1; ; repeats *= 2) {
      const start = performance.now();
      for (let k = 0; k < repeats; k++) draw();
      L.sync(into);
      const ms = performance.now() - start;
      if (ms > 0) return ms / repeats;
    }
  }

  function checkGoOn() {
    if (P.stop) throw new Stopped(P.stop);
  }

  // Both techniques over `levels` at `size`, `frames` timed frames each along the fixed orbit (after one untimed
  // frame), yielding to the browser between frames. Resolves to the sweep's JSON record.
  async function sweep({ size = [256, 256], frames = 10, levels = SWEEP_LEVELS } = {}) {
    const S = L.state, gl = S.gl;
    if (P.sweep) throw new Error("a sweep is running already");
    const gpu = gl.getExtension("EXT_disjoint_timer_query_webgl2");
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    const record = {
      kind: "sierpinski-browser-sweep", version: 1, date: new Date().toISOString(), user_agent: navigator.userAgent,
      renderer: info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER),
      vendor: info ? gl.getParameter(info.UNMASKED_VENDOR_WEBGL) : gl.getParameter(gl.VENDOR),
      size: [...size], frames, timer: gpu ? "gpu" : "frame", runs: [], refused: [],
    };
    const settings = { eps: S.config.defaults.eps, max_steps: S.config.defaults.max_steps };
    const marchTargets = L.makeTargets(size[0], size[1]);
    const rasterTargets = L.makeTargets(size[0], size[1], 3, true);
    P.sweep = record;
    P.stop = document.hidden ? "the tab was hidden" : null;
    S.paused = true;
    $("sweep-run").disabled = true;
    $("sweep-download").hidden = true;
    try {
      for (const n of levels) {
        for (const technique of ["raster", "march"]) {
          checkGoOn();
          $("sweep-status").textContent = `timing ${technique} at n = ${n} (${size[0]}×${size[1]}, ${frames} frames)…`;
          let draw, into;
          if (technique === "raster") {
            const refusal = useLevel(n);
            if (refusal) { record.refused.push({ technique, n, reason: refusal }); continue; }
            into = rasterTargets;
            draw = (camera) => raster(into, camera);
          } else {
            const programs = await L.programsFor(L.shaderQuery("bare", n, "steps"));
            into = marchTargets;
            draw = (camera) => L.march(programs, into, camera, settings);
          }
          draw(orbitCamera(0, frames));
          L.sync(into);
          const run = { technique, n, frame_ms: [], triangles: technique === "raster" ? 4 * P.count : null,
                        steps_per_pixel: null };
          let steps = 0;
          for (let k = 0; k < frames; k++) {
            await pause();
            checkGoOn();
            const camera = orbitCamera(k, frames);
            run.frame_ms.push(await timeFrame(() => draw(camera), into, gpu));
            if (technique === "march") steps += L.stepsPerPixel(into);
          }
          if (technique === "march") run.steps_per_pixel = steps / frames;
          record.runs.push(run);
          plot(record);
        }
      }
      P.sweepResult = record;
      window.browserSweep = record;
      offerDownload(record);
      $("sweep-status").textContent = `done: ${record.runs.length} runs, ${record.refused.length} refused, timer ` +
        `${record.timer === "gpu" ? "GPU (EXT_disjoint_timer_query_webgl2)" : "frame (wall time to a finished frame)"}`;
      plot(record);
      caption();
      return record;
    } catch (error) {
      if (error instanceof Stopped) {
        $("sweep-status").textContent = `stopped: ${error.message}; run it again with the tab in view`;
        return null;
      }
      $("sweep-status").textContent = `the sweep failed: ${error.message}`;
      throw error;
    } finally {
      L.freeTargets(marchTargets);
      L.freeTargets(rasterTargets);
      P.sweep = null;
      P.level = null; // the live view uploads its own level again
      S.paused = false;
      S.redraw = true;
      $("sweep-run").disabled = false;
    }
  }

  function offerDownload(record) {
    const link = $("sweep-download");
    if (link.href) URL.revokeObjectURL(link.href);
    link.href = URL.createObjectURL(new Blob([JSON.stringify(record, null, 1)], { type: "application/json" }));
    link.download = `browser-sweep-${record.size[0]}x${record.size[1]}.json`;
    link.hidden = false;
  }

  // ------------------------------------------------------------------ what the sweep found
  // {n: {raster, march}} of median frame times, and the levels where the faster technique changes.
  function leads(record) {
    const byLevel = new Map();
    for (const run of record.runs) {
      if (!byLevel.has(run.n)) byLevel.set(run.n, {});
      byLevel.get(run.n)[run.technique] = { ms: median(run.frame_ms), run };
    }
    const both = [...byLevel.entries()].filter(([, v]) => v.raster && v.march).sort((a, b) => a[0] - b[0]);
    const order = both.map(([n, v]) => ({ n, lead: v.raster.ms < v.march.ms ? "raster" : "march",
                                          raster: v.raster, march: v.march }));
    const changes = order.filter((level, k) => k > 0 && level.lead !== order[k - 1].lead);
    return { byLevel, order, changes };
  }

  function verdict(record) {
    const { order, changes } = leads(record);
    if (!order.length) return "no level was timed by both techniques";
    if (!changes.length) return `${order[0].lead} faster at every level`;
    return changes.map((c) => `crossover at n = ${c.n}: ${c.lead} faster from there`).join("; ");
  }

  function plot(record) {
    const svg = $("sweep-plot");
    const [width, height, left, bottom, top, right] = [360, 200, 44, 28, 10, 10];
    svg.replaceChildren();
    svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
    const { byLevel, changes } = leads(record);
    const points = { raster: [], march: [] };
    for (const [n, v] of byLevel) for (const t of ["raster", "march"]) if (v[t]) points[t].push([n, 1000 / v[t].ms]);
    const all = [...points.raster, ...points.march];
    if (!all.length) return;
    const maxN = Math.max(10, ...all.map((p) => p[0]));
    const fps = all.map((p) => p[1]);
    const lo = Math.floor(Math.log10(Math.min(...fps))), hi = Math.max(lo + 1, Math.ceil(Math.log10(Math.max(...fps))));
    const x = (n) => left + (width - left - right) * n / maxN;
    const y = (v) => height - bottom - (height - bottom - top) * (Math.log10(v) - lo) / (hi - lo);
    const add = (name, attributes, text) => {
      const node = document.createElementNS(SVG, name);
      for (const [k, v] of Object.entries(attributes)) node.setAttribute(k, v);
      if (text !== undefined) node.textContent = text;
      svg.append(node);
      return node;
    };
    add("line", { x1: left, y1: height - bottom, x2: width - right, y2: height - bottom, class: "axis" });
    add("line", { x1: left, y1: top, x2: left, y2: height - bottom, class: "axis" });
    for (let n = 0; n <= maxN; n += 2) add("text", { x: x(n), y: height - bottom + 14, class: "tick" }, String(n));
    for (let e = lo; e <= hi; e++) add("text", { x: left - 4, y: y(10 ** e) + 4, class: "tick y" }, String(10 ** e));
    add("text", { x: (left + width) / 2, y: height - 2, class: "label" }, "level n");
    add("text", { x: 10, y: top + 8, class: "label y" }, "fps");
    for (const change of changes) {
      add("line", { x1: x(change.n - 0.5), y1: top, x2: x(change.n - 0.5), y2: height - bottom, class: "crossover" });
    }
    for (const technique of ["raster", "march"]) {
      const list = points[technique].sort((a, b) => a[0] - b[0]);
      if (!list.length) continue;
      add("polyline", { points: list.map(([n, v]) => `${x(n)},${y(v)}`).join(" "), class: `series ${technique}` });
      for (const [n, v] of list) add("circle", { cx: x(n), cy: y(v), r: 2.5, class: `series ${technique}` });
    }
    $("sweep-verdict").textContent = verdict(record);
  }

  // The caption under the pair: what to look for, in words from what this browser's sweep measured.
  function caption() {
    const record = P.sweepResult;
    const node = $("pair-caption");
    if (!record) {
      node.textContent = "Drag either picture: both follow. Tick “status difference” to see where one hits and the " +
        "other misses (red: march only, blue: raster only). Run the browser sweep below: this caption then says " +
        "which was faster here, and by how much, from what it measured.";
      return;
    }
    const { byLevel, order, changes } = leads(record);
    const fmt = (ms) => `${ms < 10 ? ms.toFixed(2) : ms.toFixed(1)} ms`;
    const parts = [];
    const where = `In this browser's sweep (${record.size[0]}×${record.size[1]}, ${record.renderer}, ` +
      `${record.timer === "gpu" ? "GPU time" : "frame time"})`;
    if (!order.length) parts.push(`${where} no level was timed by both techniques.`);
    else if (!changes.length) parts.push(`${where} ${order[0].lead} was faster at every level timed by both (n = ${order[0].n}..${order[order.length - 1].n}).`);
    else parts.push(`${where} ` + changes.map((c, k) => `${c.lead} took the lead at n = ${c.n}` +
      (k === 0 ? ` (${order[0].lead} led from n = ${order[0].n})` : "")).join(", then ") + ".");
    const shown = byLevel.get(level());
    if (shown && shown.raster && shown.march) {
      const ratio = shown.raster.ms / shown.march.ms;
      parts.push(`At the level shown (n = ${level()}): raster ${fmt(shown.raster.ms)} a frame for ` +
        `${shown.raster.run.triangles.toLocaleString("en-US")} triangles, march ${fmt(shown.march.ms)} for ` +
        `${shown.march.run.steps_per_pixel.toFixed(1)} DE steps a pixel: ` +
        (ratio > 1 ? `march ${ratio.toFixed(1)}× faster.` : `raster ${(1 / ratio).toFixed(1)}× faster.`));
    } else if (shown && shown.march) {
      parts.push(`At the level shown (n = ${level()}) only march was timed: ${fmt(shown.march.ms)} a frame.`);
    }
    if (order.length >= 2) {
      const first = order[0], last = order[order.length - 1];
      parts.push(`From n = ${first.n} to ${last.n} raster's frame grew ${(last.raster.ms / first.raster.ms).toFixed(1)}× ` +
        `with its triangles (${(last.raster.run.triangles / first.raster.run.triangles).toLocaleString("en-US")}×), ` +
        `march's ${(last.march.ms / first.march.ms).toFixed(1)}× with its DE steps a pixel ` +
        `(${first.march.run.steps_per_pixel.toFixed(1)} to ${last.march.run.steps_per_pixel.toFixed(1)}).`);
    }
    if (record.refused.length) parts.push(`Refused: ${record.refused.map((r) => `${r.technique} n = ${r.n}`).join(", ")}.`);
    node.textContent = parts.join(" ");
  }

  // ------------------------------------------------------------------ start
  async function init() {
    await L.state.ready;
    const S = L.state;
    if (!S.gl || !S.config || !S.targets) { $("raster-error").textContent = "the live view did not start: no raster either"; return; }
    const response = await fetch("/api/live/raster");
    P.sources = await response.json();
    if (!response.ok) throw new Error(P.sources.error);
    setUp();
    resize();
    S.onResize.push(resize);
    S.afterFrame.push(drawPair);
    L.attachCamera($("raster-canvas"));
    L.attachCamera($("live-diff"));
    $("pair-diff").addEventListener("change", () => { S.redraw = true; });
    $("judge-raster").addEventListener("click", judgeRaster);
    $("sweep-run").addEventListener("click", () => {
      const size = $("sweep-size").value.split("x").map(Number);
      sweep({ size, frames: Number($("sweep-frames").value) }).catch(() => {});
    });
    const stop = (why) => () => { if (P.sweep) P.stop = why; };
    document.addEventListener("visibilitychange", () => { if (document.hidden) stop("the tab was hidden")(); });
    window.addEventListener("pagehide", stop("the page was left"));
    caption();
    S.redraw = true;
    P.ready = true;
  }

  document.addEventListener("DOMContentLoaded", () => {
    P.started = init().catch((error) => { $("raster-error").textContent = error.message; });
  });
  return { state: P, instances, refusalOf, useLevel, raster, sweep, leads, verdict, judgeRaster };
})();

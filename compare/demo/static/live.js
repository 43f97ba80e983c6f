// The live marcher: the project's lit marcher (renderers/glsl/march_lit.comp with
// the DE of scenes/glsl/sierpinski.glsl), translated to WebGL2 by
// compare/demo/webgl.py and fetched from /api/live/shader, running in this
// browser. Each frame marches into four float render targets (the planes of
// webgl.TARGETS) and a second program draws the picture from them; the
// targets are what "judge this frame" reads back and posts to /api/check,
// and what the ray budget is counted from. Uses orbit() and zoom() of app.js.
// The one WebGL2 context draws off screen (an OffscreenCanvas) and hands each
// picture to its canvas, so the live raster (pair.js) shares its targets: the
// pair's status difference is computed from both on the GPU.
"use strict";

const liveMarcher = (() => {
  const $ = (id) => document.getElementById(id);
  const FLY_FRACTION = 0.05; // of the eye's distance to the target, per key press or click
  const BUDGET_IDLE_MS = 400; // the view must rest this long before its rays are counted
  const S = {
    gl: null, glCanvas: null, config: null, programs: new Map(), current: null, targets: null, size: [0, 0],
    camera: null, frames: 0, stamps: [], visible: false, budgetTimer: null, loading: 0, redraw: true,
    frameMs: [], paused: false, afterFrame: [], onChange: [], onResize: [],
  };

  // ------------------------------------------------------------------ camera (scenes/camera.py)
  const sub = (a, b) => a.map((v, i) => v - b[i]);
  const norm = (a) => { const l = Math.hypot(...a); return a.map((v) => v / l); };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];

  // The uniforms march_lit.py sets, computed as scenes.Camera computes them (float64, then float32 in GL).
  function uniforms(camera = S.camera, size = S.size, settings = null) {
    const { eye, target, fov } = camera;
    const [width, height] = size;
    const maxSteps = settings ? settings.max_steps : Number($("live-max-steps").value);
    const eps = settings ? settings.eps : Number($("live-eps").value);
    const f = norm(sub(target, eye));
    const r = norm(cross(f, [0, 1, 0]));
    const u = cross(r, f);
    const tanHalfFov = Math.tan(fov * Math.PI / 180 / 2);
    const pixelAngle = 2 * tanHalfFov / height;
    return {
      u_eye: eye, u_forward: f, u_right: r, u_up: u, u_tan_half_fov: tanHalfFov, u_size: [width, height],
      u_max_steps: maxSteps, u_eps: eps * pixelAngle,
      u_step_factor: 1, u_max_dist: 0,
    };
  }

  // ------------------------------------------------------------------ what to draw
  function effectsText() {
    const on = ["light"];
    const lights = Number($("fx-lights").value);
    if (lights > 1) on.push(`lights:${lights}`);
    const shadows = $("fx-shadows").value;
    if (shadows === "hard") on.push("shadows");
    if (shadows === "soft") on.push("soft-shadows");
    if ($("fx-ao").checked) on.push("ao");
    if ($("fx-glow").checked) on.push("glow");
    if ($("fx-orbit-trap").checked) on.push("orbit-trap");
    const reflections = Number($("fx-reflections").value);
    if (reflections > 0) on.push(`reflections:${reflections}`);
    const copies = Number($("fx-copies").value);
    if (copies > 1) on.push(`repeat:${copies}`);
    return on.join(",");
  }

  const lit = () => $("live-scene").value === "lit";

  function shaderQuery(scene, n = $("live-n").value, aoMethod = $("fx-ao-method").value) {
    const query = { n: String(n), scene, ao_method: aoMethod };
    if (scene === "lit") query.effects = effectsText();
    return new URLSearchParams(query).toString();
  }

  // ------------------------------------------------------------------ WebGL2
  function compile(type, source) {
    const gl = S.gl;
    const shader = gl.createShader(type);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
      const log = gl.getShaderInfoLog(shader);
      gl.deleteShader(shader);
      throw new Error(`shader did not compile: ${log.trim().split("\n")[0]}`);
    }
    return shader;
  }

  function link(vertex, fragment) {
    const gl = S.gl;
    const program = gl.createProgram();
    gl.attachShader(program, compile(gl.VERTEX_SHADER, vertex));
    gl.attachShader(program, compile(gl.FRAGMENT_SHADER, fragment));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
      throw new Error(`program did not link: ${gl.getProgramInfoLog(program).trim().split("\n")[0]}`);
    }
    return program;
  }

  // The programs of one shader answer (march and display), compiled once per query.
  function build(sources) {
    return { march: link(sources.vertex, sources.march), display: link(sources.vertex, sources.display),
             defines: sources.defines };
  }

  async function programsFor(query) {
    if (!S.programs.has(query)) {
      const response = await fetch(`/api/live/shader?${query}`);
      const body = await response.json();
      if (!response.ok) throw new Error(body.error);
      S.programs.set(query, build(body));
    }
    return S.programs.get(query);
  }

  // Float render targets ({fbo, textures, depth, size}): `count` RGBA32F planes and, with `depth`, a depth buffer.
  function makeTargets(width, height, count = S.config.targets.length, depth = false) {
    const gl = S.gl;
    const made = { fbo: gl.createFramebuffer(), textures: [], depth: null, size: [width, height] };
    gl.bindFramebuffer(gl.FRAMEBUFFER, made.fbo);
    made.textures = Array.from({ length: count }, (_, k) => {
      const texture = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, texture);
      gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32F, width, height);
      for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + k, gl.TEXTURE_2D, texture, 0);
      return texture;
    });
    if (depth) {
      made.depth = gl.createRenderbuffer();
      gl.bindRenderbuffer(gl.RENDERBUFFER, made.depth);
      gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT32F, width, height);
      gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, made.depth);
    }
    gl.drawBuffers(made.textures.map((_, k) => gl.COLOR_ATTACHMENT0 + k));
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    if (status !== gl.FRAMEBUFFER_COMPLETE) {
      freeTargets(made);
      throw new Error(`float render targets are incomplete here (0x${status.toString(16)})`);
    }
    return made;
  }

  function freeTargets(made) {
    if (!made) return;
    const gl = S.gl;
    made.textures.forEach((t) => gl.deleteTexture(t));
    if (made.depth) gl.deleteRenderbuffer(made.depth);
    gl.deleteFramebuffer(made.fbo);
  }

  // The off-screen drawing buffer at `size` (each picture is drawn there, then handed to its canvas).
  function sizeDrawingBuffer([width, height]) {
    if (S.glCanvas.width !== width) S.glCanvas.width = width;
    if (S.glCanvas.height !== height) S.glCanvas.height = height;
  }

  // Hand what the default framebuffer holds to `canvas` (sized as the drawing buffer).
  function present(canvas) {
    if (canvas.width !== S.glCanvas.width) canvas.width = S.glCanvas.width;
    if (canvas.height !== S.glCanvas.height) canvas.height = S.glCanvas.height;
    if (S.glCanvas.transferToImageBitmap) {
      canvas.getContext("bitmaprenderer").transferFromImageBitmap(S.glCanvas.transferToImageBitmap());
    } else {
      canvas.getContext("2d").drawImage(S.glCanvas, 0, 0);
    }
  }

  // Wait for the GPU to finish what was drawn into `targets`: one texel read back.
  function sync(targets) {
    const gl = S.gl;
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, targets.fbo);
    gl.readBuffer(gl.COLOR_ATTACHMENT0);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.FLOAT, new Float32Array(4));
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
  }

  function setUniforms(program, values) {
    const gl = S.gl;
    for (const [name, value] of Object.entries(values)) {
      const at = gl.getUniformLocation(program, name);
      if (at === null) continue; // dropped by the compiler where unused
      if (name === "u_size") gl.uniform2i(at, value[0], value[1]);
      else if (name === "u_max_steps") gl.uniform1i(at, value);
      else if (Array.isArray(value)) gl.uniform3f(at, value[0], value[1], value[2]);
      else gl.uniform1f(at, value);
    }
  }

  // March into the float targets (`into`, at `camera`, with `settings` or the form's eps and max steps).
  function march(programs, into = S.targets, camera = S.camera, settings = null) {
    const gl = S.gl;
    const [width, height] = into.size;
    gl.bindFramebuffer(gl.FRAMEBUFFER, into.fbo);
    gl.viewport(0, 0, width, height);
    gl.useProgram(programs.march);
    setUniforms(programs.march, uniforms(camera, into.size, settings));
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  // The picture of the planes in `from` (the marcher's or the raster's) into the drawing buffer.
  function display(program, from, view = $("live-view").value, maxSteps = Number($("live-max-steps").value)) {
    const gl = S.gl;
    sizeDrawingBuffer(from.size);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, from.size[0], from.size[1]);
    gl.useProgram(program);
    ["u_hit", "u_normal", "u_radiance"].forEach((name, k) => {
      gl.activeTexture(gl.TEXTURE0 + k);
      gl.bindTexture(gl.TEXTURE_2D, from.textures[k]);
      gl.uniform1i(gl.getUniformLocation(program, name), k);
    });
    gl.uniform1i(gl.getUniformLocation(program, "u_view"), view === "steps" ? 1 : 0);
    gl.uniform1f(gl.getUniformLocation(program, "u_max_steps"), maxSteps);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  // March into the float targets; then, unless offscreen, draw the picture from them onto the live canvas.
  function draw(programs, offscreen = false) {
    march(programs);
    if (offscreen) return;
    display(programs.display, S.targets);
    present($("live-canvas"));
  }

  // Target k of `from` as rows from the top (readPixels starts at the bottom row), RGBA float32.
  function readTarget(k, from = S.targets) {
    const gl = S.gl;
    const [width, height] = from.size;
    const raw = new Float32Array(width * height * 4);
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, from.fbo);
    gl.readBuffer(gl.COLOR_ATTACHMENT0 + k);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.FLOAT, raw);
    gl.bindFramebuffer(gl.READ_FRAMEBUFFER, null);
    const rows = new Float32Array(raw.length), stride = width * 4;
    for (let row = 0; row < height; row++) rows.set(raw.subarray((height - 1 - row) * stride, (height - row) * stride), row * stride);
    return rows;
  }

  // Named planes (webgl.TARGETS) of targets, each channel a Float32Array of width * height.
  function readPlanes(names, from = S.targets) {
    const planes = {};
    S.config.targets.slice(0, from.textures.length).forEach((target, k) => {
      if (!target.some((name) => names.includes(name))) return;
      const rgba = readTarget(k, from);
      target.forEach((name, c) => {
        if (!names.includes(name)) return;
        const plane = new Float32Array(rgba.length / 4);
        for (let i = 0; i < plane.length; i++) plane[i] = rgba[4 * i + c];
        planes[name] = plane;
      });
    });
    return planes;
  }

  // ------------------------------------------------------------------ the frame loop
  // Each frame is timed by itself: the wall time from its first call to the GPU having finished it (sync);
  // its fps is 1000 / that time, averaged over the last second of frames.
  function frame(now) {
    requestAnimationFrame(frame);
    if (!S.current || !S.visible || S.paused || (!$("live-run").checked && !S.redraw)) return;
    S.redraw = false;
    const start = performance.now();
    march(S.current);
    sync(S.targets);
    const ms = performance.now() - start;
    display(S.current.display, S.targets);
    present($("live-canvas"));
    S.frames++;
    S.stamps.push(now);
    S.frameMs.push(ms);
    while (S.stamps.length && now - S.stamps[0] > 1000) { S.stamps.shift(); S.frameMs.shift(); }
    if (S.frames % 4 === 0 || S.stamps.length < 4) {
      const mean = S.frameMs.reduce((a, b) => a + b, 0) / S.frameMs.length;
      $("live-fps").textContent = mean > 0 ? `${(1000 / mean).toFixed(1)} fps` : "- fps";
      $("live-ms").textContent = `${mean.toFixed(1)} ms`;
      $("live-frames").textContent = S.frames;
    }
    S.afterFrame.forEach((hook) => hook(now));
  }

  function changed() {
    S.redraw = true;
    S.onChange.forEach((hook) => hook());
    clearTimeout(S.budgetTimer);
    S.budgetTimer = setTimeout(() => { if (S.current && !S.paused) { showBudget(countBudget()); showSteps(); } },
                               BUDGET_IDLE_MS);
  }

  async function reload() {
    const ticket = ++S.loading;
    $("live-status").textContent = "compiling the shader…";
    try {
      const programs = await programsFor(shaderQuery(lit() ? "lit" : "bare"));
      if (ticket !== S.loading) return; // a newer choice came in meanwhile
      S.current = programs;
      $("live-error").textContent = "";
      $("live-status").textContent = "";
      changed();
    } catch (error) {
      if (ticket !== S.loading) return;
      $("live-error").textContent = error.message;
      $("live-status").textContent = "";
    }
  }

  // ------------------------------------------------------------------ ray budget (seed 001)
  // Counted as `python -m compare effects` counts (renderers/march/lit.py): every
  // pixel's primary ray; the shadow and mirror rays the shader counted per pixel.
  function countBudget() {
    const [width, height] = S.size;
    const budget = { primary: width * height, shadow: 0, reflection: 0, counters: null };
    if (!lit()) return budget;
    draw(S.current, true);
    const planes = readPlanes(["shadow_rays", "mirror_rays"]);
    for (let i = 0; i < planes.shadow_rays.length; i++) {
      budget.shadow += planes.shadow_rays[i];
      budget.reflection += planes.mirror_rays[i];
    }
    budget.counters = planes;
    S.redraw = true;
    return budget;
  }

  // DE steps a pixel (the primary march's, the steps plane) of the frame at rest.
  function stepsPerPixel(from = S.targets) {
    const steps = readPlanes(["steps"], from).steps;
    let sum = 0;
    for (let i = 0; i < steps.length; i++) sum += steps[i];
    return sum / steps.length;
  }

  function showSteps() {
    draw(S.current, true);
    const pixels = S.size[0] * S.size[1];
    $("live-drew").textContent = `${pixels.toLocaleString("en-US")} primary rays, ${stepsPerPixel().toFixed(1)} DE steps a pixel`;
    S.redraw = true;
  }

  function showBudget(budget) {
    const format = (v) => Number(v).toLocaleString("en-US");
    $("budget-primary").textContent = format(budget.primary);
    $("budget-shadow").textContent = format(budget.shadow);
    $("budget-reflection").textContent = format(budget.reflection);
    $("budget-total").textContent = format(budget.primary + budget.shadow + budget.reflection);
    $("budget-scene").textContent = `${lit() ? effectsText() : "bare scene"} at ${S.size[0]}×${S.size[1]}`;
  }

  // ------------------------------------------------------------------ judge this frame
  function base64(typed) {
    const bytes = new Uint8Array(typed.buffer, typed.byteOffset, typed.byteLength);
    let text = "";
    for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(text);
  }

  // The bare scene's planes at the live camera (check's reference is the tetrahedron alone).
  async function barePlanes() {
    const programs = await programsFor(shaderQuery("bare"));
    draw(programs, true);
    const planes = readPlanes(["depth", "status", "normal_x", "normal_y", "normal_z"]);
    const count = planes.depth.length;
    const status = new Uint8Array(count), normal = new Float32Array(3 * count);
    for (let i = 0; i < count; i++) {
      status[i] = planes.status[i];
      normal[3 * i] = planes.normal_x[i]; normal[3 * i + 1] = planes.normal_y[i]; normal[3 * i + 2] = planes.normal_z[i];
    }
    S.redraw = true;
    return { depth: base64(planes.depth), status: base64(status), normal: base64(normal) };
  }

  async function judge() {
    const button = $("judge");
    button.disabled = true;
    $("judge-status").textContent = "reading the frame back…";
    try {
      if (!S.current) throw new Error("the live view has no shader yet");
      const budget = countBudget();
      showBudget(budget);
      const planes = await barePlanes();
      if (budget.counters) {
        planes.shadow_rays = base64(budget.counters.shadow_rays);
        planes.mirror_rays = base64(budget.counters.mirror_rays);
      }
      const body = {
        n: Number($("live-n").value), size: S.size, eye: S.camera.eye, target: S.camera.target, fov: S.camera.fov,
        eps: Number($("live-eps").value), max_steps: Number($("live-max-steps").value),
        shape: S.config.defaults.shape, ao_method: $("fx-ao-method").value,
        effects: lit() ? effectsText() : null, planes,
      };
      $("judge-status").textContent = "judging on the server…";
      const response = await fetch("/api/check", { method: "POST", headers: { "Content-Type": "application/json" },
                                                   body: JSON.stringify(body) });
      const answer = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
      if (!response.ok) throw new Error(answer.error);
      showVerdict(answer);
      $("judge-status").textContent = "";
    } catch (error) {
      $("judge-status").textContent = `could not judge: ${error.message}`;
    } finally {
      button.disabled = false;
    }
  }

  function showVerdict(answer) {
    const row = answer.row;
    $("verdict").textContent = answer.verdict;
    $("verdict").className = answer.passed ? "verdict pass" : "verdict fail";
    const fields = { pixels: row.mismatch_px === undefined ? null : answer.scene.size[0] * answer.scene.size[1],
                     mismatch_px: row.mismatch_px, explained: row.explained, unexplained: row.unexplained,
                     judged_px: row.judged_px, same_px: row.same_px, edge_px: row.edge_px, bad_depth_px: row.bad_depth_px };
    for (const [name, value] of Object.entries(fields)) {
      $(`judged-${name}`).textContent = value === null || value === undefined ? "-" : Number(value).toLocaleString("en-US");
    }
    $("judge-failures").textContent = answer.failures.join("\n");
    $("img-judge-status").src = answer.images.status || "";
    $("img-judge-unexplained").src = answer.images.status_unexplained || "";
    const server = answer.budget;
    const format = (b) => (b ? `${b.primary.toLocaleString("en-US")} primary, ${b.shadow.toLocaleString("en-US")} shadow, ` +
                                `${b.reflection.toLocaleString("en-US")} reflection` : "-");
    $("server-budget-frame").textContent = server ? format(server.frame) : "bare scene: primary rays only";
    $("server-budget-march").textContent = server
      ? (server.server_march ? format(server.server_march) : `refused: ${server.server_march_refused}`) : "-";
    $("server-budget-frame").dataset.counts = server ? JSON.stringify(server.frame) : "";
    $("server-budget-march").dataset.counts = server && server.server_march ? JSON.stringify(server.server_march) : "";
  }

  // ------------------------------------------------------------------ the lit view on the server
  async function renderLitOnServer() {
    const params = {
      n: $("live-n").value, size: `${S.size[0]}x${S.size[1]}`, eye: S.camera.eye.join(","),
      target: S.camera.target.join(","), fov: S.camera.fov, eps: $("live-eps").value,
      max_steps: $("live-max-steps").value, effects: effectsText(), ao_method: $("fx-ao-method").value,
    };
    for (const method of ["march", "raster", "trace"]) {
      const figure = $(`lit-${method}`);
      figure.classList.add("busy");
      const answer = await fetchRender(method, params, "/api/lit");
      figure.classList.remove("busy");
      const list = figure.querySelector("ul");
      list.replaceChildren();
      if (!answer.ok) {
        figure.querySelector("img").removeAttribute("src");
        figure.querySelector(".lit-note").textContent = answer.body.error;
        continue;
      }
      const record = answer.body;
      figure.querySelector("img").src = record.images.color;
      const rays = record.stats.rays_by_kind;
      figure.querySelector(".lit-note").textContent = `render ${formatSeconds(record.stats.render_s)}` +
        (rays ? `; rays ${Object.entries(rays).map(([k, v]) => `${k} ${v.toLocaleString("en-US")}`).join(", ")}` : "");
      for (const [name, [kind, how]] of Object.entries(record.support)) {
        const item = document.createElement("li");
        item.dataset.effect = name;
        const undrawn = kind === "not possible" || kind === "not built";
        item.className = undrawn ? "left-out" : "";
        item.textContent = `${name}: ${undrawn ? `left out (${kind})` : kind} — ${how}`;
        list.append(item);
      }
    }
  }

  // ------------------------------------------------------------------ moving the camera
  function fly(direction) {
    const { eye, target } = S.camera;
    const offset = sub(target, eye);
    const step = FLY_FRACTION * Math.hypot(...offset);
    const f = norm(offset), r = norm(cross(f, [0, 1, 0]));
    const along = { forward: f, back: f.map((v) => -v), right: r, left: r.map((v) => -v),
                    up: [0, 1, 0], down: [0, -1, 0] }[direction];
    const move = along.map((v) => v * step);
    S.camera.eye = eye.map((v, i) => v + move[i]);
    S.camera.target = target.map((v, i) => v + move[i]);
    changed();
  }

  const KEYS = { w: "forward", s: "back", a: "left", d: "right", e: "up", q: "down",
                 ArrowUp: "forward", ArrowDown: "back", ArrowLeft: "left", ArrowRight: "right" };

  function attachCamera(canvas) {
    let drag = null;
    canvas.addEventListener("pointerdown", (event) => {
      drag = { x: event.clientX, y: event.clientY, eye: S.camera.eye };
      canvas.setPointerCapture(event.pointerId);
      canvas.focus();
      event.preventDefault();
    });
    canvas.addEventListener("pointermove", (event) => {
      if (!drag) return;
      S.camera.eye = orbit(drag.eye, S.camera.target, event.clientX - drag.x, event.clientY - drag.y);
      changed();
    });
    const end = () => { drag = null; };
    canvas.addEventListener("pointerup", end);
    canvas.addEventListener("pointercancel", end);
    canvas.addEventListener("wheel", (event) => {
      event.preventDefault();
      S.camera.eye = zoom(S.camera.eye, S.camera.target, Math.exp(Math.max(-1, Math.min(1, event.deltaY * 0.001))));
      changed();
    }, { passive: false });
    canvas.addEventListener("keydown", (event) => {
      if (KEYS[event.key]) { fly(KEYS[event.key]); event.preventDefault(); }
    });
  }

  function resetCamera() {
    const d = S.config.defaults;
    S.camera = { eye: [...d.eye], target: [...d.target], fov: d.fov };
    changed();
  }

  function resize() {
    const [width, height] = $("live-size").value.split("x").map(Number);
    S.size = [width, height];
    const canvas = $("live-canvas");
    canvas.width = width;
    canvas.height = height;
    freeTargets(S.targets);
    S.targets = makeTargets(width, height);
    S.onResize.forEach((hook) => hook());
    changed();
  }

  function offscreenContext() {
    const options = { antialias: false, depth: false, preserveDrawingBuffer: false };
    if (typeof OffscreenCanvas !== "undefined") {
      S.glCanvas = new OffscreenCanvas(256, 256);
      const gl = S.glCanvas.getContext("webgl2", options);
      if (gl) return gl;
    }
    S.glCanvas = document.createElement("canvas");
    return S.glCanvas.getContext("webgl2", options);
  }

  async function init() {
    const canvas = $("live-canvas");
    S.gl = offscreenContext();
    if (!S.gl) { $("live-error").textContent = "this browser has no WebGL2: the live view cannot run here"; return; }
    if (!S.gl.getExtension("EXT_color_buffer_float")) {
      $("live-error").textContent = "this browser cannot render to float targets (EXT_color_buffer_float): the live view cannot run here";
      return;
    }
    const info = S.gl.getExtension("WEBGL_debug_renderer_info");
    $("live-gpu").textContent = info ? S.gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : S.gl.getParameter(S.gl.RENDERER);
    S.config = await (await fetch("/api/live/config")).json();
    const d = S.config.defaults;
    $("live-n").max = S.config.limits.max_level;
    $("live-n").value = d.n;
    $("live-n-value").textContent = d.n;
    $("live-eps").value = d.eps;
    $("live-max-steps").value = d.max_steps;
    $("fx-reflections").max = S.config.limits.max_reflections;
    resetCamera();
    resize();
    attachCamera(canvas);
    document.querySelectorAll("[data-fly]").forEach((button) => button.addEventListener("click", () => fly(button.dataset.fly)));
    $("live-n").addEventListener("input", () => { $("live-n-value").textContent = $("live-n").value; reload(); });
    $("fx-reflections").addEventListener("input", () => { $("fx-reflections-value").textContent = $("fx-reflections").value; });
    $("live-controls").addEventListener("change", (event) => {
      if (event.target.id === "live-size") resize();
      if (["live-eps", "live-max-steps", "live-view", "live-run"].includes(event.target.id)) changed();
      else if (event.target.id !== "live-size" && event.target.id !== "live-n") reload();
    });
    $("live-controls").addEventListener("submit", (event) => event.preventDefault());
    $("live-reset").addEventListener("click", resetCamera);
    $("judge").addEventListener("click", judge);
    $("lit-render").addEventListener("click", renderLitOnServer);
    new IntersectionObserver((entries) => { S.visible = entries[0].isIntersecting; S.redraw = true; }).observe(canvas);
    await reload();
    requestAnimationFrame(frame);
  }

  // S.ready: settled once the live view has its context, config, targets and first shader (or has said why not).
  document.addEventListener("DOMContentLoaded", () => {
    S.ready = init().catch((error) => { $("live-error").textContent = error.message; });
  });
  return { state: S, uniforms, judge, countBudget, build, programsFor, draw, readPlanes, march, display, present,
           sync, sizeDrawingBuffer, attachCamera, makeTargets, freeTargets, readTarget, stepsPerPixel, shaderQuery, link, base64, showVerdict, changed,
           // A test hook: draw (and judge) the current choice with these sources instead of the server's.
           useSources(sources) {
             S.loading++;
             S.current = build(sources);
             S.programs.set(shaderQuery(lit() ? "lit" : "bare"), S.current);
             changed();
           } };
})();

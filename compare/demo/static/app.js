// The demo page: read the controls, ask /api/render once per method (the
// server renders one at a time anyway), show images, figures and refusals.
// Renders are coalesced: while one view is rendering, further changes only
// mark the view dirty, and the latest view is rendered next.
"use strict";

const METHODS = ["raster", "trace", "march"];
// The order the server is asked in: march builds no mesh, so its picture never waits on a level's mesh build.
const RENDER_ORDER = ["march", "raster", "trace"];
// Defaults and limits come from the server (/api/config: the Python declarations), never typed here.
let CONFIG = null;
const ORBIT_RADIANS_PER_PIXEL = 0.01;
const MAX_PITCH = 1.5; // radians; the camera may not look straight along up (0,1,0)
const RETRIES_WHEN_BUSY = 4;

const $ = (id) => document.getElementById(id);
const state = { running: false, dirty: false, results: {}, timer: null };

function readVector(prefix) {
  return ["x", "y", "z"].map((axis) => Number($(`${prefix}-${axis}`).value));
}

function writeVector(prefix, values) {
  ["x", "y", "z"].forEach((axis, i) => { $(`${prefix}-${axis}`).value = Number(values[i].toFixed(4)); });
}

function readParams() {
  return {
    n: $("n").value,
    size: $("size").value.trim(),
    eye: readVector("eye").join(","),
    target: readVector("target").join(","),
    fov: $("fov").value,
    eps: $("eps").value,
    max_steps: $("max-steps").value,
    step_factor: $("step-factor").value,
    precision: $("precision").value,
  };
}

function enabledMethods() {
  return RENDER_ORDER.filter((m) => $(`method-${m}`).checked);
}

async function fetchRender(method, params, path = "/api/render") {
  const url = `${path}?${new URLSearchParams({ method, ...params })}`;
  for (let attempt = 0; ; attempt++) {
    let response;
    try {
      response = await fetch(url);
    } catch (error) {
      return { ok: false, body: { error: `the server did not answer (${error.message})` } };
    }
    const body = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
    // 503 with Retry-After: the queue was full; anything else is the answer.
    if (response.status === 503 && response.headers.get("Retry-After") && attempt < RETRIES_WHEN_BUSY) {
      await new Promise((resolve) => setTimeout(resolve, 500 * (attempt + 1)));
      continue;
    }
    return { ok: response.ok, status: response.status, body };
  }
}

function formatSeconds(s) {
  if (s === null || s === undefined) return "-";
  return s < 1 ? `${(s * 1000).toFixed(1)} ms` : `${s.toFixed(2)} s`;
}

function formatCount(v) {
  return v === null || v === undefined ? "-" : Number(v).toLocaleString("en-US");
}

function formatPercent(p) {
  return p > 0 && p < 0.01 ? `${p.toExponential(1)}%` : `${p.toFixed(2)}%`;
}

function formatError(v) {
  if (v === null || v === undefined) return "-";
  return v === 0 ? "0" : Number(v).toExponential(1);
}

function cell(field, text) {
  const td = document.createElement("td");
  td.dataset.field = field;
  td.textContent = text;
  return td;
}

function showRow(method, record) {
  const row = $(`row-${method}`);
  const s = record.stats, e = record.errors;
  const mismatch = `${formatCount(e.status_mismatch_px)} px (${formatPercent(e.status_mismatch_percent)})` +
    (e.reference === "exact" ? "" : ` of ${formatCount(e.judged_px)} sampled`);
  row.replaceChildren(row.firstElementChild,
    cell("setup_s", formatSeconds(s.setup_s)), cell("render_s", formatSeconds(s.render_s)),
    cell("readback_s", formatSeconds(s.readback_s)), cell("triangles", formatCount(s.triangles)),
    cell("rays", formatCount(s.rays)), cell("de_evals", formatCount(s.de_evals)),
    cell("status_mismatch", mismatch), cell("off_edge", formatCount(e.off_edge_px)),
    cell("depth_rel_max", `${formatError(e.depth_interior_rel_max)} / ${formatError(e.depth_rel_max)}`),
    cell("cached", record.cached ? "yes" : "no"));
  row.classList.remove("refused");
}

function showRowMessage(method, text, refused) {
  const row = $(`row-${method}`);
  const td = document.createElement("td");
  td.colSpan = 10;
  td.textContent = text;
  td.className = "pending";
  row.replaceChildren(row.firstElementChild, td);
  row.classList.toggle("refused", refused);
}

function showDiffAndSteps() {
  const chosen = state.results[$("diff-method").value];
  if (chosen) $("img-diff").src = chosen.images.diff;
  else $("img-diff").removeAttribute("src"); // that method is off or was refused: no map to show
  const march = state.results.march;
  if (march && march.images.steps) {
    $("img-steps").src = march.images.steps;
    $("steps-top").textContent = march.settings.max_steps;
  }
}

function showResult(method, record) {
  state.results[method] = record;
  const img = $(`img-${method}`);
  img.src = record.images.color;
  img.closest("figure").classList.remove("refused", "off");
  showRow(method, record);
  showDiffAndSteps();
}

function showRefusal(method, message) {
  delete state.results[method];
  $(`img-${method}`).closest("figure").classList.add("refused");
  showRowMessage(method, message, true);
}

function setProgress(text) {
  $("progress").textContent = text;
}

// While a render runs, ask the server what its worker is doing, so a slow
// mesh level reads "rendering trace n=11 ... 6.0 s" instead of a frozen page.
async function pollProgress(label) {
  while (state.running) {
    await new Promise((resolve) => setTimeout(resolve, 600));
    if (!state.running) return;
    try {
      const progress = await (await fetch("/api/progress")).json();
      if (progress.busy && state.running) {
        const queued = progress.queued ? `, ${progress.queued} queued` : "";
        setProgress(`rendering ${progress.busy} … ${progress.busy_s.toFixed(1)} s${queued}`);
      }
    } catch (error) {
      setProgress(`${label} (no progress from the server: ${error.message})`);
    }
  }
}

async function renderOnce() {
  const params = readParams();
  const errors = [];
  for (const method of METHODS) {
    if (!$(`method-${method}`).checked) {
      $(`img-${method}`).closest("figure").classList.add("off");
      showRowMessage(method, "off", false);
    }
  }
  for (const method of enabledMethods()) {
    if (state.dirty) return null; // a newer view is waiting: this one is stale
    setProgress(`rendering ${method} n=${params.n} at ${params.size} …`);
    $(`img-${method}`).closest("figure").classList.add("busy");
    const answer = await fetchRender(method, params);
    $(`img-${method}`).closest("figure").classList.remove("busy");
    if (answer.ok) {
      showResult(method, answer.body);
    } else {
      errors.push(`${method}: ${answer.body.error}`);
      showRefusal(method, answer.body.error);
    }
  }
  return errors;
}

async function renderAll() {
  if (state.running) { state.dirty = true; return; }
  state.running = true;
  pollProgress("rendering");
  try {
    do {
      state.dirty = false;
      const errors = await renderOnce();
      if (errors !== null) $("error").textContent = errors.join("\n");
    } while (state.dirty);
  } finally {
    state.running = false;
    setProgress("");
  }
}

function scheduleRender(delay = 150) {
  clearTimeout(state.timer);
  state.timer = setTimeout(renderAll, delay);
}

// Orbit about the target: yaw about the up axis, pitch towards it.
function orbit(eye, target, dx, dy) {
  const offset = eye.map((v, i) => v - target[i]);
  const r = Math.hypot(...offset) || 1;
  let yaw = Math.atan2(offset[0], offset[2]);
  let pitch = Math.asin(Math.max(-1, Math.min(1, offset[1] / r)));
  yaw -= dx * ORBIT_RADIANS_PER_PIXEL;
  pitch = Math.max(-MAX_PITCH, Math.min(MAX_PITCH, pitch + dy * ORBIT_RADIANS_PER_PIXEL));
  return [Math.cos(pitch) * Math.sin(yaw), Math.sin(pitch), Math.cos(pitch) * Math.cos(yaw)]
    .map((v, i) => target[i] + r * v);
}

function zoom(eye, target, factor) {
  return eye.map((v, i) => target[i] + (v - target[i]) * factor);
}

function attachDrag(img) {
  let drag = null;
  img.addEventListener("pointerdown", (event) => {
    drag = { x: event.clientX, y: event.clientY, eye: readVector("eye"), target: readVector("target") };
    img.setPointerCapture(event.pointerId);
    event.preventDefault();
  });
  img.addEventListener("pointermove", (event) => {
    if (!drag) return;
    writeVector("eye", orbit(drag.eye, drag.target, event.clientX - drag.x, event.clientY - drag.y));
    scheduleRender(60);
  });
  const end = () => { if (drag) { drag = null; scheduleRender(0); } };
  img.addEventListener("pointerup", end);
  img.addEventListener("pointercancel", end);
  img.addEventListener("wheel", (event) => {
    event.preventDefault();
    const factor = Math.exp(Math.max(-1, Math.min(1, event.deltaY * 0.001)));
    writeVector("eye", zoom(readVector("eye"), readVector("target"), factor));
    scheduleRender(100);
  }, { passive: false });
}

function resetView() {
  const d = CONFIG.defaults;
  writeVector("eye", d.eye);
  writeVector("target", d.target);
  $("fov").value = d.fov;
  scheduleRender(0);
}

// The form's values, bounds and choices from /api/config.
function applyConfig(config) {
  const d = config.defaults;
  const range = (id, [low, high]) => {
    if (low !== null) $(id).min = low;
    if (high !== null) $(id).max = high;
  };
  $("n").max = config.limits.max_level;
  $("n").value = d.n;
  $("size").value = d.size;
  writeVector("eye", d.eye);
  writeVector("target", d.target);
  $("fov").value = d.fov;
  range("fov", config.limits.fov);
  for (const [name, id] of [["eps", "eps"], ["max_steps", "max-steps"], ["step_factor", "step-factor"]]) {
    $(id).value = d[name];
    range(id, config.limits[name]);
  }
  $("precision").replaceChildren(...config.choices.precision.map((value) => new Option(value, value, false,
                                                                                       value === d.precision)));
}

async function init() {
  CONFIG = await (await fetch("/api/config")).json();
  applyConfig(CONFIG);
  $("n").addEventListener("input", () => { $("n-value").textContent = $("n").value; scheduleRender(); });
  $("controls").addEventListener("change", (event) => { if (event.target.id !== "n") scheduleRender(); });
  $("controls").addEventListener("submit", (event) => { event.preventDefault(); scheduleRender(0); });
  $("diff-method").addEventListener("change", showDiffAndSteps);
  $("reset-view").addEventListener("click", resetView);
  document.querySelectorAll(".results .view img").forEach(attachDrag); // the server's views, not the live section's
  $("n-value").textContent = $("n").value;
  renderAll();
}

document.addEventListener("DOMContentLoaded", () => { init().catch((error) => { console.error(error); }); });

// uniplan planning page: edit a scene, plan it with POST /v1/plans, track it with
// POST /v1/rollouts. Plain JS and SVG; the wire format is the contract's (SI units, radians).
"use strict";

(() => {
  const SVG_NS = "http://www.w3.org/2000/svg";
  const DEG = Math.PI / 180;
  const PLAN_DEBOUNCE_MS = 200;
  const NEW_DISC_RADIUS = 0.6;
  const HEADING_ARROW_SPACING_PX = 80;
  const POSE_MIN_RADIUS_PX = 8; // a start or goal smaller than this is drawn this size
  const KEY_STORAGE = "uniplan.apiKey";

  // ---- State --------------------------------------------------------------------------

  /** The problem being edited, in the contract's shape (fields the page does not edit,
   * such as samples or options from a loaded file, are kept and sent as they are). */
  let scene = defaultScene();
  let plan = null; // the last plan drawn (a 200 of /v1/plans)
  let planScene = null; // the scene that plan was made for
  let cubicPlan = null; // the cubic at plan.final_time, when overlaid
  let rollout = null; // the last 200 of /v1/rollouts
  let state = "idle"; // "idle" | "planning" | "error"
  let errors = []; // the errors[] shown now ({field, message})
  let planCount = 0;
  let requestSeq = 0;
  let planTimer = null;
  let selectedDisc = null;
  let drag = null;
  let view = fitView(scene);
  const animation = { running: false, progress: 0, x: null, y: null, frame: null };

  function defaultScene() {
    return {
      start: { x: 0, y: 0, theta: 0, v: 0 },
      goal: { x: 5, y: 5, theta: 0, v: 0 },
      obstacles: [{ x: 2.5, y: 2.5, radius: 1 }], // the exam's disc, as the README's screenshot
      robot_radius: 0.2,
      method: "optimal",
      weights: { omega: 0.1, time: 1.0 },
      final_time: null,
      limits: { v_max: null, omega_max: null, a_max: null, wheel_speed_max: null, track_width: null },
    };
  }

  /** A loaded problem with the page's defaults filled in. */
  function normaliseScene(problem) {
    if (typeof problem !== "object" || problem === null || Array.isArray(problem)) {
      throw new Error("a problem is a JSON object");
    }
    if (typeof problem.start !== "object" || typeof problem.goal !== "object") {
      throw new Error("a problem needs start and goal");
    }
    const isNumber = (value) => typeof value === "number" && Number.isFinite(value);
    for (const which of ["start", "goal"]) {
      if (!isNumber(problem[which].x) || !isNumber(problem[which].y)) {
        throw new Error(`${which} needs numbers x and y`);
      }
    }
    (Array.isArray(problem.obstacles) ? problem.obstacles : []).forEach((d, index) => {
      if (!d || !isNumber(d.x) || !isNumber(d.y) || !isNumber(d.radius)) {
        throw new Error(`obstacles.${index} needs numbers x, y and radius`);
      }
    });
    const base = defaultScene();
    return {
      ...base,
      ...problem,
      start: { ...base.start, ...problem.start },
      goal: { ...base.goal, ...problem.goal },
      obstacles: Array.isArray(problem.obstacles) ? problem.obstacles.map((d) => ({ ...d })) : [],
      weights: { ...base.weights, ...(problem.weights || {}) },
      limits: { ...base.limits, ...(problem.limits || {}) },
    };
  }

  // ---- Elements -----------------------------------------------------------------------

  const $ = (selector) => document.querySelector(selector);
  const svg = $("#scene");
  const panel = $("#panel");
  const discRows = $("#disc-table tbody");
  const apiKeyInput = $("#api-key");

  function el(name, attrs = {}, parent = null) {
    const node = document.createElementNS(SVG_NS, name);
    for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
    if (parent) parent.appendChild(node);
    return node;
  }

  // Layers of the scene, bottom to top. The world group flips y, so its coordinates are metres.
  const gridLayer = el("g", { class: "grid" }, svg);
  const world = el("g", { id: "world", transform: "scale(1,-1)" }, svg);
  const discLayer = el("g", { id: "discs" }, world);
  const cubicLayer = el("g", { id: "cubic" }, world);
  // The tracked path lies under the plan: wide and pale, so that the plan stays in view where
  // the robot has caught up with it.
  const trackLayer = el("g", { id: "track" }, world);
  const planLayer = el("g", { id: "plan" }, world);
  const rolloutLayer = el("g", { id: "rollout" }, world);
  const poseLayer = el("g", { id: "poses" }, world);
  const legendLayer = el("g", { class: "legend" }, svg);

  // ---- View ---------------------------------------------------------------------------

  /** A square-ish box around the start, goal and discs, with a margin. */
  function fitView(s) {
    const xs = [s.start.x, s.goal.x];
    const ys = [s.start.y, s.goal.y];
    for (const d of s.obstacles) {
      xs.push(d.x - d.radius, d.x + d.radius);
      ys.push(d.y - d.radius, d.y + d.radius);
    }
    const finite = (values) => values.filter((value) => Number.isFinite(value));
    const [fx, fy] = [finite(xs), finite(ys)];
    const xmin = Math.min(...fx), xmax = Math.max(...fx), ymin = Math.min(...fy), ymax = Math.max(...fy);
    const size = Math.max(xmax - xmin, ymax - ymin, 2) * 1.3 + 1;
    const cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
    return { xmin: cx - size / 2, ymin: cy - size / 2, size };
  }

  function applyView() {
    const { xmin, ymin, size } = view;
    svg.setAttribute("viewBox", `${xmin} ${-(ymin + size)} ${size} ${size}`);
    svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  }

  /** World metres per screen pixel, for sizes that should look the same at any zoom. */
  function metresPerPixel() {
    const ctm = world.getScreenCTM();
    return ctm && ctm.a ? 1 / ctm.a : view.size / 600;
  }

  function toWorld(clientX, clientY) {
    const point = svg.createSVGPoint();
    point.x = clientX;
    point.y = clientY;
    const p = point.matrixTransform(world.getScreenCTM().inverse());
    return { x: p.x, y: p.y };
  }

  function worldToClient(x, y) {
    const point = svg.createSVGPoint();
    point.x = x;
    point.y = y;
    const p = point.matrixTransform(world.getScreenCTM());
    return { x: p.x, y: p.y };
  }

  // ---- Drawing the scene ----------------------------------------------------------------

  function clear(node) {
    while (node.firstChild) node.removeChild(node.firstChild);
  }

  function fmt(value, digits = 3) {
    if (value === null || value === undefined) return "–";
    if (!Number.isFinite(value)) return String(value);
    return Number(value).toFixed(digits);
  }

  function drawGrid() {
    clear(gridLayer);
    const { xmin, ymin, size } = view;
    // The visible box is wider or taller than the view when the aspect ratios differ.
    const rect = svg.getBoundingClientRect();
    const aspect = rect.height > 0 ? rect.width / rect.height : 1;
    const w = aspect >= 1 ? size * aspect : size;
    const h = aspect >= 1 ? size : size / aspect;
    const x0 = xmin + size / 2 - w / 2, y0 = ymin + size / 2 - h / 2;
    const step = niceStep(Math.max(w, h) / 10);
    const font = metresPerPixel() * 12;
    for (let gx = Math.ceil(x0 / step) * step; gx <= x0 + w; gx += step) {
      el("line", { x1: gx, x2: gx, y1: -y0, y2: -(y0 + h), class: Math.abs(gx) < 1e-9 ? "axis" : "" }, gridLayer);
      if (gx > x0 + w - font * 6) continue; // leave room for the unit
      const label = el("text", { x: gx + font * 0.3, y: -(y0 + font * 0.5), "font-size": font }, gridLayer);
      label.textContent = `${round(gx)}`;
    }
    for (let gy = Math.ceil(y0 / step) * step; gy <= y0 + h; gy += step) {
      el("line", { y1: -gy, y2: -gy, x1: x0, x2: x0 + w, class: Math.abs(gy) < 1e-9 ? "axis" : "" }, gridLayer);
      const label = el("text", { x: x0 + font * 0.3, y: -gy - font * 0.3, "font-size": font }, gridLayer);
      label.textContent = `${round(gy)}`;
    }
    const unit = el("text", { x: x0 + w - font * 0.5, y: -(y0 + font * 0.5), "font-size": font, "text-anchor": "end" }, gridLayer);
    unit.textContent = "x, y in m";
  }

  function round(value) {
    return Math.round(value * 1000) / 1000;
  }

  function niceStep(raw) {
    const power = 10 ** Math.floor(Math.log10(raw));
    for (const factor of [1, 2, 5, 10]) if (factor * power >= raw) return factor * power;
    return 10 * power;
  }

  function fieldHasError(prefix) {
    return errors.some((e) => e.field === prefix || e.field.startsWith(`${prefix}.`));
  }

  /** A disc is marked when an error names it, or names an end pose lying inside it. */
  function discHasError(index) {
    const inside = new RegExp(`\\bobstacle ${index}\\b`);
    return fieldHasError(`obstacles.${index}`) || errors.some((e) => inside.test(e.message));
  }

  function drawDiscs() {
    clear(discLayer);
    const knobRadius = metresPerPixel() * 6;
    const inflation = Number(scene.robot_radius) || 0;
    scene.obstacles.forEach((d, index) => {
      const group = el("g", { "data-index": index, class: discHasError(index) ? "bad" : "" }, discLayer);
      el("circle", { cx: d.x, cy: d.y, r: Math.max(d.radius + inflation, 0), class: "inflated" }, group);
      el("circle", {
        cx: d.x, cy: d.y, r: Math.max(d.radius, 1e-3),
        class: index === selectedDisc ? "disc selected" : "disc",
        "data-drag": "disc", "data-index": index,
      }, group);
      el("circle", {
        cx: d.x + d.radius, cy: d.y, r: knobRadius, class: "knob",
        "data-drag": "radius", "data-index": index,
      }, group);
    });
  }

  function drawPoses() {
    clear(poseLayer);
    const mpp = metresPerPixel();
    for (const which of ["start", "goal"]) {
      const pose = scene[which];
      const group = el("g", { class: `pose ${which}${fieldHasError(which) ? " bad" : ""}`, id: `pose-${which}` }, poseLayer);
      const length = mpp * 42;
      const tipX = pose.x + length * Math.cos(pose.theta), tipY = pose.y + length * Math.sin(pose.theta);
      el("line", { x1: pose.x, y1: pose.y, x2: tipX, y2: tipY, class: "arrow" }, group);
      // The robot's own size, so that the clearance of an end pose can be judged by eye.
      const radius = Math.max(mpp * POSE_MIN_RADIUS_PX, Number(scene.robot_radius) || 0);
      el("circle", { cx: pose.x, cy: pose.y, r: radius, class: "body", "data-drag": which }, group);
      el("circle", { cx: tipX, cy: tipY, r: mpp * 6, class: "knob", "data-drag": `${which}-heading` }, group);
    }
  }

  function polylinePoints(xs, ys) {
    const parts = [];
    for (let i = 0; i < xs.length; i++) parts.push(`${xs[i]},${ys[i]}`);
    return parts.join(" ");
  }

  function drawPlan() {
    clear(planLayer);
    clear(cubicLayer);
    const stale = state === "error" ? " stale" : "";
    if (cubicPlan && overlayCubic()) {
      const c = cubicPlan.trajectory;
      el("polyline", { id: "cubic-path", class: `cubic-path${stale}`, points: polylinePoints(c.x, c.y) }, cubicLayer);
    }
    if (!plan) return;
    const tr = plan.trajectory;
    el("polyline", { id: "plan-path", class: `plan-path${stale}`, points: polylinePoints(tr.x, tr.y) }, planLayer);
    drawHeadingArrows(tr, stale);
  }

  /** Small arrowheads along the path, one every HEADING_ARROW_SPACING_PX of its length,
   * pointing along the heading (sparse, so that they read as arrows, not as hatching). */
  function drawHeadingArrows(tr, stale) {
    const group = el("g", { class: `heading-arrows${stale}`, id: "heading-arrows" }, planLayer);
    const mpp = metresPerPixel();
    const spacing = mpp * HEADING_ARROW_SPACING_PX;
    const [ahead, behind, half] = [mpp * 9, mpp * 6, mpp * 6.5];
    let travelled = 0;
    let next = spacing / 2;
    for (let i = 1; i < tr.x.length - 1; i++) {
      travelled += Math.hypot(tr.x[i] - tr.x[i - 1], tr.y[i] - tr.y[i - 1]);
      if (travelled < next) continue;
      next += spacing;
      const c = Math.cos(tr.theta[i]), s = Math.sin(tr.theta[i]);
      const tip = [tr.x[i] + ahead * c, tr.y[i] + ahead * s];
      const left = [tr.x[i] - behind * c - half * s, tr.y[i] - behind * s + half * c];
      const right = [tr.x[i] - behind * c + half * s, tr.y[i] - behind * s - half * c];
      el("path", { d: `M${tip} L${left} L${tr.x[i]},${tr.y[i]} L${right} Z` }, group);
    }
  }

  /** The legend's entries: only what the scene draws now. */
  function legendItems() {
    const items = [];
    if (plan) items.push({ kind: "line", cls: "plan-path", text: "plan (arrows: heading)" });
    if (plan && cubicPlan && overlayCubic()) items.push({ kind: "line", cls: "cubic-path", text: "cubic baseline" });
    if (rollout) items.push({ kind: "line", cls: "tracked-path", text: "tracked robot" });
    const radius = Number(scene.robot_radius) || 0;
    if (scene.obstacles.length) {
      items.push({ kind: "disc", cls: "disc", text: "disc" });
      if (radius > 0) items.push({ kind: "line", cls: "inflated", text: "disc + robot radius" });
    }
    const drawnToScale = radius >= metresPerPixel() * POSE_MIN_RADIUS_PX;
    const poses = radius <= 0
      ? "start, goal (a point robot)"
      : drawnToScale
        ? `start, goal: the robot's size (r ${round(radius)} m)`
        : `start, goal (robot r ${round(radius)} m, drawn larger)`;
    items.push({ kind: "pose", cls: "pose-swatch", text: poses });
    return items;
  }

  function drawLegend() {
    clear(legendLayer);
    const { xmin, ymin, size } = view;
    const rect = svg.getBoundingClientRect();
    const aspect = rect.height > 0 ? rect.width / rect.height : 1;
    const h = aspect >= 1 ? size : size / aspect;
    const w = aspect >= 1 ? size * aspect : size;
    const mpp = metresPerPixel();
    const font = mpp * 12;
    const items = legendItems();
    const rows = [];
    let top = -(ymin + size / 2 + h / 2) + mpp * 6 + font * 1.3;
    for (const item of items) {
      const mid = top - font * 0.35;
      const swatch = item.kind === "line"
        ? el("line", { x1: 0, x2: mpp * 24, y1: mid, y2: mid, class: item.cls }, legendLayer)
        : el("circle", { cx: mpp * 12, cy: mid, r: mpp * 6, class: item.cls }, legendLayer);
      const label = el("text", { x: mpp * 30, y: top, "font-size": font, "data-legend": item.cls }, legendLayer);
      label.textContent = item.text;
      rows.push([swatch, label]);
      top += font * 1.5;
    }
    // Right-aligned in the visible box, as wide as its longest text.
    const longest = Math.max(...rows.map(([, label]) => label.getComputedTextLength()));
    const width = mpp * 30 + longest;
    const left = xmin + size / 2 + w / 2 - width - mpp * 12;
    for (const [swatch, label] of rows) {
      swatch.setAttribute("transform", `translate(${left},0)`);
      label.setAttribute("x", left + mpp * 30);
    }
    const box = el("rect", {
      x: left - mpp * 6, y: -(ymin + size / 2 + h / 2) + mpp * 6,
      width: width + mpp * 12, height: font * (1.5 * items.length + 0.4), rx: mpp * 4, class: "legend-box",
    });
    legendLayer.insertBefore(box, legendLayer.firstChild);
  }

  function drawScene() {
    applyView();
    drawGrid();
    drawDiscs();
    drawPlan();
    drawPoses();
    drawLegend();
    svg.dataset.discs = String(scene.obstacles.length);
  }

  // ---- Profiles -----------------------------------------------------------------------

  function drawProfile(target, label, series) {
    clear(target);
    const rect = target.getBoundingClientRect();
    const W = Math.max(rect.width, 200), H = Math.max(rect.height, 100);
    target.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const pad = { left: 46, right: 10, top: 20, bottom: 26 };
    const title = el("text", { x: pad.left, y: 14, "font-size": 12 }, target);
    title.textContent = label;
    const drawn = series.filter((s) => s.t && s.t.length > 1);
    if (!drawn.length) return;
    const tmax = Math.max(...drawn.map((s) => s.t[s.t.length - 1]));
    let vmin = Math.min(0, ...drawn.map((s) => Math.min(...s.values)));
    let vmax = Math.max(0, ...drawn.map((s) => Math.max(...s.values)));
    if (vmax - vmin < 1e-9) { vmax += 1; vmin -= 1; }
    const sx = (t) => pad.left + (t / tmax) * (W - pad.left - pad.right);
    const sy = (v) => H - pad.bottom - ((v - vmin) / (vmax - vmin)) * (H - pad.top - pad.bottom);
    const vstep = niceStep((vmax - vmin) / 4);
    for (let v = Math.ceil(vmin / vstep) * vstep; v <= vmax + 1e-12; v += vstep) {
      el("line", { x1: pad.left, x2: W - pad.right, y1: sy(v), y2: sy(v), class: Math.abs(v) < 1e-12 ? "zero" : "gridline" }, target);
      const text = el("text", { x: pad.left - 4, y: sy(v) + 4, "font-size": 11, "text-anchor": "end" }, target);
      text.textContent = `${round(v)}`;
    }
    const tstep = niceStep(tmax / 6);
    for (let t = 0; t <= tmax + 1e-12; t += tstep) {
      if (sx(t) > W - pad.right - 40) continue; // leave room for the unit
      const text = el("text", { x: sx(t), y: H - 8, "font-size": 11, "text-anchor": "middle" }, target);
      text.textContent = `${round(t)}`;
    }
    const tl = el("text", { x: W - pad.right, y: H - 8, "font-size": 11, "text-anchor": "end" }, target);
    tl.textContent = "t (s)";
    el("rect", { x: pad.left, y: pad.top, width: W - pad.left - pad.right, height: H - pad.top - pad.bottom, class: "frame" }, target);
    for (const s of drawn) {
      const points = s.t.map((t, i) => `${sx(t)},${sy(s.values[i])}`).join(" ");
      el("polyline", { points, class: `curve ${s.cls || ""}` }, target);
    }
  }

  function drawProfiles() {
    const series = (key) => {
      const out = [];
      if (plan) out.push({ t: plan.trajectory.t, values: plan.trajectory[key] });
      if (cubicPlan && overlayCubic()) out.push({ t: cubicPlan.trajectory.t, values: cubicPlan.trajectory[key], cls: "cubic-curve" });
      if (rollout) out.push({ t: rollout.trajectory.t, values: rollout.trajectory[key], cls: "robot-curve" });
      return out;
    };
    drawProfile($("#profile-v"), "v(t) (m/s)", series("v"));
    drawProfile($("#profile-omega"), "ω(t) (rad/s)", series("omega"));
  }

  // ---- Summary ------------------------------------------------------------------------

  function showSummary() {
    const status = $("#plan-status");
    const numbers = $("#plan-numbers");
    const cubic = $("#cubic-numbers");
    const violations = $("#violations");
    if (!plan) {
      status.textContent = state === "planning" ? "planning…" : "no plan yet";
      status.className = `status ${state}`;
      return;
    }
    const note = { planning: " (planning…)", error: " (last good plan)", idle: "" }[state];
    status.textContent = `${plan.status}${note}`;
    status.className = `status ${state === "planning" ? "planning" : plan.status}`;
    numbers.classList.toggle("stale", state === "error");
    const clearance = plan.clearance ? `${fmt(plan.clearance.certified_lower_bound)} m` : "– (no discs)";
    const solve = plan.solver ? `${fmt(plan.solver.wall_time_ms, 1)} ms (${plan.solver.iterations} iterations)` : "closed form";
    numbers.textContent =
      `method ${plan.method} · cost ${fmt(plan.cost.total)} (effort ${fmt(plan.cost.effort)} + time ${fmt(plan.cost.time)})` +
      ` · final time ${fmt(plan.final_time, 2)} s · certified clearance ${clearance} · solve ${solve}`;
    numbers.dataset.status = plan.status;
    if (cubicPlan && overlayCubic()) {
      const heading = cubicPlan.boundary_error.heading;
      cubic.textContent =
        `cubic at ${fmt(cubicPlan.final_time, 2)} s: cost ${fmt(cubicPlan.cost.total)}, ` +
        `heading error ${fmt(heading / DEG, 1)}° (${fmt(heading)} rad), ${cubicPlan.status}`;
    } else {
      cubic.textContent = "";
    }
    violations.textContent = (plan.violations || []).length
      ? `violations: ${plan.violations.map((v) => `${v.constraint} by ${fmt(v.amount)}`).join(", ")}`
      : "";
  }

  // ---- Panel --------------------------------------------------------------------------

  function getPath(object, path) {
    return path.split(".").reduce((node, key) => (node == null ? undefined : node[key]), object);
  }

  function setPath(object, path, value) {
    const keys = path.split(".");
    let node = object;
    for (const key of keys.slice(0, -1)) {
      if (typeof node[key] !== "object" || node[key] === null) node[key] = {};
      node = node[key];
    }
    node[keys[keys.length - 1]] = value;
  }

  function sceneInputs() {
    return [...panel.querySelectorAll("input[data-field], select[data-field]")].filter(
      (input) => !input.closest("#disc-table") && input.type !== "file" && input !== apiKeyInput && !input.id.startsWith("rollout-"),
    );
  }

  function showValue(input, value) {
    if (document.activeElement === input) return; // never fight the user's typing
    if (input.tagName === "SELECT") {
      input.value = value;
    } else if (value === null || value === undefined) {
      input.value = "";
    } else {
      input.value = input.dataset.unit === "deg" ? String(round(value / DEG * 10) / 10) : String(round(value));
    }
  }

  function syncPanel() {
    for (const input of sceneInputs()) showValue(input, getPath(scene, input.dataset.field));
    syncDiscTable();
  }

  function syncDiscTable() {
    const rows = discRows.querySelectorAll("tr");
    if (rows.length !== scene.obstacles.length) {
      clear(discRows);
      scene.obstacles.forEach((_, index) => discRows.appendChild(discRow(index)));
    }
    discRows.querySelectorAll("tr").forEach((row, index) => {
      row.classList.toggle("selected", index === selectedDisc);
      for (const input of row.querySelectorAll("input")) {
        showValue(input, getPath(scene, input.dataset.field));
      }
    });
  }

  function discRow(index) {
    const row = document.createElement("tr");
    row.dataset.field = `obstacles.${index}`;
    const number = document.createElement("td");
    number.textContent = String(index);
    row.appendChild(number);
    for (const key of ["x", "y", "radius"]) {
      const cell = document.createElement("td");
      const input = document.createElement("input");
      input.type = "number";
      input.step = "any";
      input.dataset.field = `obstacles.${index}.${key}`;
      input.setAttribute("aria-label", `disc ${index} ${key} (m)`);
      input.addEventListener("input", () => onFieldInput(input));
      input.addEventListener("focus", () => { selectedDisc = index; drawDiscs(); syncDiscTable(); });
      cell.appendChild(input);
      row.appendChild(cell);
    }
    const cell = document.createElement("td");
    const remove = document.createElement("button");
    remove.type = "button";
    remove.textContent = "×";
    remove.title = `delete disc ${index}`;
    remove.setAttribute("aria-label", `delete disc ${index}`);
    remove.addEventListener("click", () => deleteDisc(index));
    cell.appendChild(remove);
    row.appendChild(cell);
    return row;
  }

  /** Read one panel field into the scene; an empty optional field is null. */
  function onFieldInput(input) {
    const field = input.dataset.field;
    let value;
    if (input.tagName === "SELECT") {
      value = input.value;
    } else if (input.value.trim() === "") {
      if (!("optional" in input.dataset)) {
        showErrors([{ field, message: "required" }], "");
        return;
      }
      value = null;
    } else {
      value = Number(input.value);
      if (!Number.isFinite(value)) {
        showErrors([{ field, message: "must be a number" }], "");
        return;
      }
      if (input.dataset.unit === "deg") value *= DEG;
    }
    setPath(scene, field, value);
    sceneChanged({ redrawPanel: false });
  }

  function addDisc(x, y, radius = NEW_DISC_RADIUS) {
    scene.obstacles.push({ x: round(x), y: round(y), radius });
    selectedDisc = scene.obstacles.length - 1;
    sceneChanged();
  }

  function deleteDisc(index) {
    scene.obstacles.splice(index, 1);
    selectedDisc = null;
    sceneChanged();
  }

  // ---- Errors -------------------------------------------------------------------------

  /** The panel element an error's field names: the field itself, or its nearest parent. */
  function elementForField(field) {
    const parts = field.split(".");
    while (parts.length) {
      const name = parts.join(".");
      const found = panel.querySelector(`[data-field="${CSS.escape(name)}"]`);
      if (found) return found;
      parts.pop();
    }
    return null;
  }

  function clearErrors() {
    errors = [];
    for (const node of panel.querySelectorAll(".field-error")) node.remove();
    for (const node of panel.querySelectorAll(".invalid")) node.classList.remove("invalid");
    const general = $("#general-error");
    general.hidden = true;
    general.textContent = "";
  }

  function showErrors(list, detail) {
    clearErrors();
    errors = list.map((e) => ({ field: String(e.field), message: String(e.message) }));
    const unplaced = [];
    for (const error of errors) {
      const target = elementForField(error.field);
      if (!target) {
        unplaced.push(`${error.field}: ${error.message}`);
        continue;
      }
      const message = document.createElement(target.tagName === "TR" ? "td" : "span");
      message.className = target.tagName === "TR" ? "field-error row-error" : "field-error";
      message.dataset.errorFor = error.field;
      message.setAttribute("role", "alert");
      message.textContent = error.message;
      target.classList.add("invalid");
      if (target.tagName === "FIELDSET") {
        target.querySelector("legend").after(message);
      } else if (target.tagName === "TR") {
        message.colSpan = 5;
        const row = document.createElement("tr");
        row.className = "field-error";
        row.appendChild(message);
        target.after(row);
      } else {
        (target.closest("label") || target.parentElement).appendChild(message);
      }
    }
    const general = $("#general-error");
    const text = unplaced.length ? unplaced.join("; ") : (errors.length ? "" : detail);
    general.textContent = text;
    general.hidden = !text;
    setState("error");
    drawScene();
    showSummary();
  }

  function setState(next) {
    state = next;
    document.body.dataset.state = next;
  }

  // ---- Service ------------------------------------------------------------------------

  function headers() {
    const result = { "content-type": "application/json", accept: "application/json" };
    const key = apiKeyInput.value.trim();
    if (key) result["X-API-Key"] = key;
    return result;
  }

  /** POST a body; resolves to {ok, body} or to {ok: false, problem} for an error. */
  async function post(path, body) {
    let response;
    try {
      response = await fetch(path, { method: "POST", headers: headers(), body: JSON.stringify(body) });
    } catch (error) {
      return { ok: false, problem: { detail: `cannot reach the service (${error.message})`, errors: [] } };
    }
    let payload = null;
    try {
      payload = await response.json();
    } catch {
      payload = null;
    }
    if (response.ok && payload) return { ok: true, body: payload };
    const problem = payload && typeof payload === "object" ? payload : {};
    let list = Array.isArray(problem.errors) ? problem.errors : [];
    if (response.status === 401) list = [{ field: "api_key", message: problem.detail || "missing or wrong X-API-Key" }];
    const title = problem.title || `HTTP ${response.status}`;
    return { ok: false, problem: { detail: `${title}: ${problem.detail || ""}`, errors: list } };
  }

  function problemBody() {
    return JSON.parse(JSON.stringify(scene));
  }

  function overlayCubic() {
    return $("#overlay-cubic").checked && scene.method !== "cubic";
  }

  function schedulePlan() {
    clearTimeout(planTimer);
    planTimer = setTimeout(requestPlan, PLAN_DEBOUNCE_MS);
  }

  async function requestPlan() {
    const seq = ++requestSeq;
    const body = problemBody();
    setState("planning");
    showSummary();
    const answer = await post("/v1/plans", body);
    if (seq !== requestSeq) return; // a newer scene is being planned
    if (!answer.ok) {
      showErrors(answer.problem.errors, answer.problem.detail);
      return;
    }
    let cubic = null;
    if (overlayCubic()) {
      const cubicAnswer = await post("/v1/plans", { ...body, method: "cubic", final_time: answer.body.final_time });
      if (seq !== requestSeq) return;
      cubic = cubicAnswer.ok ? cubicAnswer.body : null;
    }
    clearErrors();
    if (rollout) clearRollout();
    plan = answer.body;
    planScene = body;
    cubicPlan = cubic;
    planCount += 1;
    document.body.dataset.planCount = String(planCount);
    setState("idle");
    drawScene();
    drawProfiles();
    showSummary();
  }

  function rolloutBody() {
    const number = (id) => Number($(id).value);
    return {
      plan: { final_time: plan.final_time, flat_outputs: plan.flat_outputs, phases: plan.phases },
      controller: { epsilon: number("#rollout-epsilon"), gain: number("#rollout-gain") },
      initial_error: { x: number("#rollout-x"), y: number("#rollout-y"), theta: number("#rollout-theta") * DEG },
      obstacles: planScene.obstacles,
      robot_radius: planScene.robot_radius,
    };
  }

  async function requestRollout() {
    if (!plan) {
      showErrors([], "plan first: there is no plan to track");
      return;
    }
    const answer = await post("/v1/rollouts", rolloutBody());
    if (!answer.ok) {
      showErrors(answer.problem.errors, answer.problem.detail);
      return;
    }
    clearErrors();
    setState("idle");
    rollout = answer.body;
    showMetrics(rollout.metrics);
    drawScene(); // undims the plan if an error had dimmed it
    drawProfiles();
    animate();
  }

  /** A new plan makes the last run stale: stop it and take it off the page. */
  function clearRollout() {
    cancelAnimationFrame(animation.frame);
    Object.assign(animation, { running: false, progress: 0, x: null, y: null });
    svg.dataset.animProgress = "0";
    rollout = null;
    clear(rolloutLayer);
    clear(trackLayer);
    clear($("#metrics"));
  }

  function showMetrics(metrics) {
    const list = $("#metrics");
    clear(list);
    const rows = [
      ["max_position_error", "max P error", "m"],
      ["rms_position_error", "rms P error", "m"],
      ["final_position_error", "final P error", "m"],
      ["final_heading_error", "final heading error", "rad"],
      ["final_wheel_position_error", "final wheel-point error", "m"],
      ["max_abs_v", "max |v|", "m/s"],
      ["max_abs_omega", "max |ω|", "rad/s"],
      ["saturated_fraction", "saturated", "%"],
      ["min_clearance", "tracked clearance", "m"],
    ];
    for (const [key, label, unit] of rows) {
      if (!(key in metrics)) continue;
      const term = document.createElement("dt");
      term.textContent = label;
      const value = document.createElement("dd");
      value.dataset.metric = key;
      const number = key === "saturated_fraction" ? metrics[key] * 100 : metrics[key];
      value.textContent = number === null ? "–" : `${fmt(number, unit === "%" ? 1 : 3)} ${unit}`;
      list.append(term, value);
    }
  }

  // ---- Rollout animation --------------------------------------------------------------

  function animate() {
    cancelAnimationFrame(animation.frame);
    const tr = rollout.trajectory;
    const ref = rollout.reference;
    const duration = tr.t[tr.t.length - 1];
    const playback = Math.min(Math.max(duration / 2, 2), 6) * 1000; // ms, twice real time at most 6 s
    clear(rolloutLayer);
    clear(trackLayer);
    const tracked = el("polyline", { id: "tracked-path", class: "tracked-path", points: "" }, trackLayer);
    const reference = el("circle", { r: metresPerPixel() * 5, class: "reference-point" }, rolloutLayer);
    const robot = el("g", { id: "robot", class: "robot" }, rolloutLayer);
    const size = Math.max(Number(planScene.robot_radius) || 0, metresPerPixel() * 9);
    el("circle", { cx: 0, cy: 0, r: size, class: "hull" }, robot);
    el("line", { x1: 0, y1: 0, x2: size * 1.6, y2: 0, class: "nose" }, robot);
    const began = performance.now();
    animation.running = true;
    const step = (now) => {
      const progress = Math.min((now - began) / playback, 1);
      const t = progress * duration;
      let i = 0;
      // t is increasing on an even grid: index by proportion, then correct.
      i = Math.min(tr.t.length - 1, Math.max(0, Math.round(progress * (tr.t.length - 1))));
      while (i < tr.t.length - 1 && tr.t[i] < t) i++;
      robot.setAttribute("transform", `translate(${tr.x[i]},${tr.y[i]}) rotate(${tr.theta[i] / DEG})`);
      reference.setAttribute("cx", ref.x[i]);
      reference.setAttribute("cy", ref.y[i]);
      tracked.setAttribute("points", polylinePoints(tr.x.slice(0, i + 1), tr.y.slice(0, i + 1)));
      animation.progress = progress;
      animation.x = tr.x[i];
      animation.y = tr.y[i];
      svg.dataset.animProgress = progress.toFixed(3);
      if (progress < 1) {
        animation.frame = requestAnimationFrame(step);
      } else {
        animation.running = false;
      }
    };
    animation.frame = requestAnimationFrame(step);
  }

  // ---- Scene changes ------------------------------------------------------------------

  function sceneChanged({ redrawPanel = true } = {}) {
    if (redrawPanel) syncPanel();
    else syncDiscTable();
    drawScene();
    schedulePlan();
  }

  function loadScene(problem) {
    scene = normaliseScene(problem);
    selectedDisc = null;
    view = fitView(scene);
    clearRollout();
    sceneChanged();
  }

  // ---- Pointer editing ----------------------------------------------------------------

  svg.addEventListener("pointerdown", (event) => {
    if (event.button !== 0) return;
    const target = event.target.closest("[data-drag]");
    const p = toWorld(event.clientX, event.clientY);
    svg.setPointerCapture(event.pointerId);
    if (!target) {
      drag = { kind: "background", x0: event.clientX, y0: event.clientY, point: p };
      return;
    }
    holdSummaryHeight(true);
    const kind = target.dataset.drag;
    const index = target.dataset.index === undefined ? null : Number(target.dataset.index);
    if (kind === "disc") {
      selectedDisc = index;
      const d = scene.obstacles[index];
      drag = { kind, index, dx: d.x - p.x, dy: d.y - p.y };
      drawDiscs();
      syncDiscTable();
    } else if (kind === "start" || kind === "goal") {
      drag = { kind, dx: scene[kind].x - p.x, dy: scene[kind].y - p.y };
    } else {
      drag = { kind, index };
    }
    event.preventDefault();
  });

  svg.addEventListener("pointermove", (event) => {
    if (!drag || drag.kind === "background") return;
    const p = toWorld(event.clientX, event.clientY);
    if (drag.kind === "disc") {
      const d = scene.obstacles[drag.index];
      d.x = round(p.x + drag.dx);
      d.y = round(p.y + drag.dy);
    } else if (drag.kind === "radius") {
      const d = scene.obstacles[drag.index];
      d.radius = round(Math.max(0.05, Math.hypot(p.x - d.x, p.y - d.y)));
    } else if (drag.kind === "start" || drag.kind === "goal") {
      scene[drag.kind].x = round(p.x + drag.dx);
      scene[drag.kind].y = round(p.y + drag.dy);
    } else if (drag.kind.endsWith("-heading")) {
      const pose = scene[drag.kind.replace("-heading", "")];
      pose.theta = Math.atan2(p.y - pose.y, p.x - pose.x);
    }
    drag.moved = true;
    sceneChanged();
  });

  /** While a drag lasts, the summary may grow but not shrink: the scene under the pointer
   * keeps its size when a line of text goes (a rollout's metrics, a violation). */
  function holdSummaryHeight(hold) {
    const summary = $("#summary");
    summary.style.minHeight = hold ? `${summary.getBoundingClientRect().height}px` : "";
  }

  svg.addEventListener("pointerup", (event) => {
    if (!drag) return;
    holdSummaryHeight(false);
    const finished = drag;
    drag = null;
    if (finished.kind === "background") {
      const moved = Math.hypot(event.clientX - finished.x0, event.clientY - finished.y0);
      if (moved < 5) addDisc(finished.point.x, finished.point.y);
    }
  });

  svg.addEventListener("pointercancel", () => { drag = null; holdSummaryHeight(false); });

  document.addEventListener("keydown", (event) => {
    const typing = event.target.closest && event.target.closest("input, select, textarea");
    if (typing || selectedDisc === null) return;
    if (event.key === "Delete" || event.key === "Backspace") {
      deleteDisc(selectedDisc);
      event.preventDefault();
    } else if (event.key === "Escape") {
      selectedDisc = null;
      drawDiscs();
      syncDiscTable();
    }
  });

  // ---- Panel wiring -------------------------------------------------------------------

  for (const input of sceneInputs()) {
    input.addEventListener(input.tagName === "SELECT" ? "change" : "input", () => onFieldInput(input));
  }
  $("#overlay-cubic").addEventListener("change", () => schedulePlan());
  $("#add-disc").addEventListener("click", () => {
    addDisc((scene.start.x + scene.goal.x) / 2, (scene.start.y + scene.goal.y) / 2);
  });
  $("#run-rollout").addEventListener("click", requestRollout);
  $("#fit-view").addEventListener("click", () => {
    view = fitView(scene);
    drawScene();
  });

  // localStorage may be unavailable (privacy settings): the key then lasts for the visit.
  try {
    apiKeyInput.value = localStorage.getItem(KEY_STORAGE) || "";
  } catch {
    apiKeyInput.value = "";
  }
  apiKeyInput.addEventListener("input", () => {
    try {
      localStorage.setItem(KEY_STORAGE, apiKeyInput.value.trim());
    } catch {
      // not stored; still sent with every request
    }
    schedulePlan();
  });

  // ---- Files --------------------------------------------------------------------------

  function download(name, type, text) {
    const url = URL.createObjectURL(new Blob([text], { type }));
    const link = document.createElement("a");
    link.href = url;
    link.download = name;
    document.body.appendChild(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }

  function planCsv(p) {
    const tr = p.trajectory;
    const columns = ["t", "x", "y", "theta", "v", "omega"];
    const lines = [columns.join(",")];
    for (let i = 0; i < tr.t.length; i++) lines.push(columns.map((c) => tr[c][i]).join(","));
    return `${lines.join("\n")}\n`;
  }

  // The geometry of a problem as a table (weights, limits and method are in the JSON):
  // one row each for start, goal, every disc and the robot radius, in m, rad and m/s.
  function problemCsv(p) {
    const lines = ["kind,x,y,theta,v,radius"];
    for (const kind of ["start", "goal"]) {
      const pose = p[kind];
      lines.push([kind, pose.x, pose.y, pose.theta ?? 0, pose.v ?? 0, ""].join(","));
    }
    for (const d of p.obstacles ?? []) lines.push(["obstacle", d.x, d.y, "", "", d.radius].join(","));
    lines.push(["robot", "", "", "", "", p.robot_radius ?? 0].join(","));
    return `${lines.join("\n")}\n`;
  }

  $("#download-problem-csv").addEventListener("click", () => {
    download("uniplan-problem.csv", "text/csv", problemCsv(problemBody()));
  });
  $("#download-problem").addEventListener("click", () => {
    download("uniplan-problem.json", "application/json", `${JSON.stringify(problemBody(), null, 2)}\n`);
  });
  $("#download-plan-json").addEventListener("click", () => {
    if (plan) download("uniplan-plan.json", "application/json", `${JSON.stringify(plan, null, 2)}\n`);
  });
  $("#download-plan-csv").addEventListener("click", () => {
    if (plan) download("uniplan-plan.csv", "text/csv", planCsv(plan));
  });
  $("#load-problem").addEventListener("change", async (event) => {
    const file = event.target.files[0];
    if (!file) return;
    try {
      loadScene(JSON.parse(await file.text()));
    } catch (error) {
      showErrors([{ field: "load", message: `not a problem: ${error.message}` }], "");
    }
    event.target.value = "";
  });

  window.addEventListener("resize", () => { drawScene(); drawProfiles(); });

  // ---- Hooks for tests and the console ------------------------------------------------

  window.uniplan = {
    get scene() { return problemBody(); },
    get plan() { return plan; },
    get cubicPlan() { return cubicPlan; },
    get rollout() { return rollout; },
    get state() { return state; },
    get errors() { return errors.slice(); },
    get planCount() { return planCount; },
    get animation() { return { running: animation.running, progress: animation.progress, x: animation.x, y: animation.y }; },
    worldToClient,
    loadScene,
  };

  syncPanel();
  drawScene();
  drawProfiles();
  requestPlan();
})();

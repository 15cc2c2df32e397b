// Spinoza dashboard: uses only the REST API under /api and the WebSocket /api/stream.
(function () {
  "use strict";

  const DRAG_PIXELS = 5;          // a press that moves farther than this draws a box
  const POLL_MS = 500;            // /api/state polling when the stream is down
  const RECONNECT_MS = 3000;      // retry the stream this often while polling
  const MAP_MS = 1000;            // occupancy grid refresh
  const OBSTACLES_MS = 2000;      // true obstacles refresh (other clients may edit)
  const MOVERS_MS = 250;          // true walkers refresh (4 Hz) in a world that has them
  const WORLD_CHECK_MS = 2000;    // in a world without walkers: how often to look for edits
  const NOTICE_MS = 6000;         // a command's message stays this long unless the outcome changes
  const IMAGES_MS = 1000;         // live images refresh
  const ROBOT_RADIUS = 0.2;       // m, for drawing only
  const MAX_COVERAGE_POINTS = 2000;
  const NEW_BOX = { angle: 0, height: 1.0, texture: "noise" };
  const SCALE_BAR_LENGTHS = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100];  // m
  const SCALE_BAR_MIN_PX = 60;    // the scale bar is the shortest length at least this long
  const COLOURS = {
    wall: "#9c5b34",              // the true walls, filled
    wallEdge: "#6d3d20",
    obstacle: "#e67e22",          // the true obstacles, outlined
    obstacleSelected: "#d35400",
    mover: "#8e24aa",             // the true walkers, filled discs
    moverEdge: "#ffffff",
    path: "#1e88e5",
    goal: "#d81b60",
    robot: "rgba(46, 125, 50, 0.85)",
    robotHeading: "#1b5e20",
    track: "#00acc1",             // the robot's tracks (its belief): cyan rings, dashed when standing
  };

  const $ = (id) => document.getElementById(id);
  const mapCanvas = $("map");
  const mapCtx = mapCanvas.getContext("2d");
  const covCanvas = $("coverage");
  const covCtx = covCanvas.getContext("2d");
  const statusEl = $("status");

  let map = null;            // {resolution, origin, width, height} of the last grid
  let mapImage = null;       // offscreen canvas, one pixel a cell, north up
  let obstacles = [];        // [{id, spec}]
  let world = null;          // GET /api/world: the true walls, obstacles and walkers (display only)
  let movers = [];           // the true walkers, refreshed from /api/world/movers
  let selected = null;       // id of the selected obstacle
  let state = null;          // last state
  let coverage = [];         // [[sim time, explored fraction]]
  let coverageKey = null;    // scenario/seed the coverage belongs to
  let press = null;          // {x, y, dragging, cx, cy} in canvas CSS pixels
  let view = { scale: 1, widthM: 1, heightM: 1 };
  let notice = null;         // {text, kind, key, until}: a command's message over the outcome

  // -- status line ---------------------------------------------------------------------------------
  // The line says what the simulation is doing or how it ended, from the state (mode, status,
  // running, error, metrics); a command's message shows over it until the outcome changes or
  // NOTICE_MS pass.
  function setStatus(text, kind) {
    statusEl.textContent = text;
    statusEl.className = "status" + (kind ? " " + kind : "");
  }

  function point(xy) {
    return "(" + xy[0].toFixed(2) + ", " + xy[1].toFixed(2) + ") m";
  }

  const UNKNOWN_REASONS = [
    ["too_close_to_obstacles", "too close to obstacles"],
    ["enclosed", "enclosed"],
    ["unobservable", "unobservable (no texture to see)"],
    ["too_small", "too small a region to seek"],
  ];

  function unknownLeftText(left) {
    if (!left || typeof left.unknown_cells !== "number") return "";
    if (left.unknown_cells === 0) return " (no unknown cell left)";
    const reasons = UNKNOWN_REASONS.filter(([key]) => left[key] > 0).map(([key, words]) => left[key] + " " + words);
    return " (" + left.unknown_cells + " unknown cells left" + (reasons.length ? ": " + reasons.join(", ") : "") + ")";
  }

  // What the status line says of a state: {text, kind}, kind "" | "ok" | "warn" | "error".
  function describe(s) {
    const paused = " – paused: nothing moves until Resume";
    const m = s.metrics || {};
    if (s.error) return { text: "Stopped by an error: " + s.error + " (Resume or Reset goes on)", kind: "error" };
    if (s.mode === "done" || s.status === "explored") {
      return { text: "Explored" + unknownLeftText(m.unknown_left), kind: "ok" };
    }
    if (s.status === "unreachable") {
      return { text: "Unreachable: no safe path to " + (s.goal ? "the goal " + point(s.goal) : "the goal") +
        " on the map the robot has", kind: "error" };
    }
    if (s.status === "reached") {
      return { text: "Reached " + (s.goal ? "the goal " + point(s.goal) : "the goal"), kind: "ok" };
    }
    if (s.mode === "explore") {
      if (!s.running) return { text: "Exploring" + paused, kind: "warn" };
      const explored = typeof m.explored_fraction === "number" ? ": " + percent(m.explored_fraction) + " explored" : "";
      return { text: "Exploring" + explored, kind: "" };
    }
    if (s.mode === "goto") {
      const where = s.goal ? " to " + point(s.goal) : "";
      if (!s.running) return { text: "Going" + where + paused, kind: "warn" };
      const left = typeof s.distance_remaining === "number" ? ": " + s.distance_remaining.toFixed(2) + " m to go" : "";
      return { text: "Going" + where + left, kind: "" };
    }
    if (!s.running) return { text: "Paused: Resume runs the simulation again", kind: "warn" };
    return { text: "Stopped: click the map to set a goal, or Explore", kind: "" };
  }

  function outcomeKey(s) {
    return s ? [s.scenario, s.seed, s.mode, s.status, s.running, s.error, JSON.stringify(s.goal)].join("|") : "";
  }

  function notify(text, kind) {
    notice = { text: text, kind: kind, key: outcomeKey(state), until: Date.now() + NOTICE_MS };
    renderStatus();
  }

  function renderStatus() {
    if (notice && (Date.now() > notice.until || notice.key !== outcomeKey(state))) notice = null;
    if (notice) setStatus(notice.text, notice.kind);
    else if (state) { const d = describe(state); setStatus(d.text, d.kind); }
  }

  function errorText(status, body) {
    if (body && body.detail !== undefined) {
      const d = body.detail;
      if (typeof d === "string") return d;
      if (Array.isArray(d)) {
        return d.map((e) => {
          const loc = Array.isArray(e.loc) ? e.loc.filter((p) => p !== "body").join(".") : "";
          return (loc ? loc + ": " : "") + (e.msg || JSON.stringify(e));
        }).join("; ");
      }
      return JSON.stringify(d);
    }
    return "HTTP " + status;
  }

  async function api(method, path, body) {
    const options = { method: method, headers: {} };
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
    const response = await fetch(path, options);
    let data = null;
    const text = await response.text();
    if (text) {
      try { data = JSON.parse(text); } catch (e) { data = null; }
    }
    if (!response.ok) {
      const error = new Error(errorText(response.status, data));
      error.status = response.status;
      throw error;
    }
    return data;
  }

  // ``label`` names the command in a failure's message; ``done``, if given, is the message of its
  // success (commands whose outcome the state shows give none).
  async function command(label, method, path, body, done) {
    try {
      const result = await api(method, path, body);
      if (done) notify(done, "ok");
      return result;
    } catch (error) {
      notify(label + " failed" + (error.status ? " (" + error.status + ")" : "") + ": " + error.message, "error");
      return null;
    }
  }

  // -- coordinates ---------------------------------------------------------------------------------
  // The view spans the robot's map (which grows with what it sees: the known extent) and the
  // world's bounds, so that obstacles beyond the known map can be seen and edited.
  function viewBounds() {
    let x0 = map.origin[0], y0 = map.origin[1];
    let x1 = x0 + map.width * map.resolution, y1 = y0 + map.height * map.resolution;
    if (world && world.size) {
      x0 = Math.min(x0, 0); y0 = Math.min(y0, 0);
      x1 = Math.max(x1, world.size[0]); y1 = Math.max(y1, world.size[1]);
    }
    return { x0: x0, y0: y0, widthM: x1 - x0, heightM: y1 - y0 };
  }

  function layoutCanvas() {
    if (!map) return;
    const bounds = viewBounds();
    const widthM = bounds.widthM;
    const heightM = bounds.heightM;
    const cssWidth = Math.max(100, mapCanvas.parentElement.clientWidth);
    const maxHeight = Math.max(200, window.innerHeight * 0.75);
    let scale = cssWidth / widthM;
    if (heightM * scale > maxHeight) scale = maxHeight / heightM;
    const w = Math.round(widthM * scale);
    const h = Math.round(heightM * scale);
    const dpr = window.devicePixelRatio || 1;
    if (mapCanvas.width !== Math.round(w * dpr) || mapCanvas.height !== Math.round(h * dpr)) {
      mapCanvas.width = Math.round(w * dpr);
      mapCanvas.height = Math.round(h * dpr);
    }
    mapCanvas.style.width = w + "px";
    mapCanvas.style.height = h + "px";
    view = { scale: scale, widthM: widthM, heightM: heightM, dpr: dpr, x0: bounds.x0, y0: bounds.y0 };
  }

  function toCanvas(x, y) {
    return [(x - view.x0) * view.scale, (view.heightM - (y - view.y0)) * view.scale];
  }

  function toWorld(px, py) {
    return [view.x0 + px / view.scale, view.y0 + view.heightM - py / view.scale];
  }

  function eventPixels(event) {
    const rect = mapCanvas.getBoundingClientRect();
    return [event.clientX - rect.left, event.clientY - rect.top];
  }

  // -- geometry of obstacles -----------------------------------------------------------------------
  function boxCorners(spec) {
    const c = Math.cos(spec.angle || 0), s = Math.sin(spec.angle || 0);
    const hw = spec.size[0] / 2, hh = spec.size[1] / 2;
    return [[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]].map(([u, v]) =>
      [spec.center[0] + c * u - s * v, spec.center[1] + s * u + c * v]);
  }

  // A table's four legs: squares of side leg_size in the top's corners, flush with its edges (as
  // spinoza.sim.world.table_solids builds them).
  function tableLegs(spec) {
    const c = Math.cos(spec.angle || 0), s = Math.sin(spec.angle || 0);
    const leg = spec.leg_size === undefined ? 0.05 : spec.leg_size;
    const dx = (spec.size[0] - leg) / 2, dy = (spec.size[1] - leg) / 2;
    return [[-dx, -dy], [dx, -dy], [dx, dy], [-dx, dy]].map(([u, v]) => boxCorners({
      center: [spec.center[0] + c * u - s * v, spec.center[1] + s * u + c * v],
      size: [leg, leg],
      angle: spec.angle || 0,
    }));
  }

  function pointInPolygon(x, y, points) {
    let inside = false;
    for (let i = 0, j = points.length - 1; i < points.length; j = i++) {
      const [xi, yi] = points[i], [xj, yj] = points[j];
      if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) inside = !inside;
    }
    return inside;
  }

  function obstacleContains(spec, x, y) {
    if (spec.type === "circle") return Math.hypot(x - spec.center[0], y - spec.center[1]) <= spec.radius;
    if (spec.type === "box") return pointInPolygon(x, y, boxCorners(spec));
    if (spec.type === "polygon") return pointInPolygon(x, y, spec.points);
    if (spec.type === "table") return pointInPolygon(x, y, boxCorners(spec));  // the top's footprint
    return false;
  }

  function obstacleAt(x, y) {
    for (let i = obstacles.length - 1; i >= 0; i--) {
      if (obstacleContains(obstacles[i].spec, x, y)) return obstacles[i].id;
    }
    return null;
  }

  // -- drawing the map -----------------------------------------------------------------------------
  let drawQueued = false;
  function requestDraw() {
    if (drawQueued) return;
    drawQueued = true;
    window.requestAnimationFrame(() => { drawQueued = false; drawMap(); });
  }

  function buildMapImage(data) {
    const off = document.createElement("canvas");
    off.width = data.width;
    off.height = data.height;
    const ctx = off.getContext("2d");
    const img = ctx.createImageData(data.width, data.height);
    for (let r = 0; r < data.height; r++) {
      const row = data.occupancy[r];
      const yPix = data.height - 1 - r;  // row 0 is the world's minimum y: bottom of the image
      for (let c = 0; c < data.width; c++) {
        const v = row[c];
        const shade = v === 1 ? 34 : v === 0 ? 245 : 140;
        const k = (yPix * data.width + c) * 4;
        img.data[k] = shade; img.data[k + 1] = shade; img.data[k + 2] = shade; img.data[k + 3] = 255;
      }
    }
    ctx.putImageData(img, 0, 0);
    return off;
  }

  function tracePolygon(points) {
    mapCtx.beginPath();
    points.forEach(([x, y], i) => {
      const [px, py] = toCanvas(x, y);
      if (i === 0) mapCtx.moveTo(px, py); else mapCtx.lineTo(px, py);
    });
    mapCtx.closePath();
  }

  function traceSolid(solid) {
    if (solid.outline) {
      tracePolygon(solid.outline);
    } else {
      const [px, py] = toCanvas(solid.center[0], solid.center[1]);
      mapCtx.beginPath();
      mapCtx.arc(px, py, solid.radius * view.scale, 0, 2 * Math.PI);
    }
  }

  // The true walls, filled, one rectangle per segment (their union is the wall).
  function drawWalls() {
    if (!world) return;
    mapCtx.fillStyle = COLOURS.wall;
    mapCtx.beginPath();
    world.walls.forEach((wall) => {
      wall.outline.forEach(([x, y], i) => {
        const [px, py] = toCanvas(x, y);
        if (i === 0) mapCtx.moveTo(px, py); else mapCtx.lineTo(px, py);
      });
      mapCtx.closePath();
    });
    mapCtx.fill("nonzero");
  }

  // The true walkers where they are now: filled discs (or boxes) with a white rim.
  function drawMovers() {
    movers.forEach((m) => {
      traceSolid(m);
      mapCtx.fillStyle = COLOURS.mover;
      mapCtx.fill();
      mapCtx.lineWidth = 1.5;
      mapCtx.strokeStyle = COLOURS.moverEdge;
      mapCtx.stroke();
    });
  }

  // The robot's tracks (state.tracks: its belief, not the truth): a ring at the track's centre and
  // radius (dashed when it stands), and a line through its predicted centres to 2 s ahead.
  function drawTracks(tracks) {
    tracks.forEach((t) => {
      const [px, py] = toCanvas(t.x, t.y);
      mapCtx.beginPath();
      mapCtx.arc(px, py, Math.max(3, t.radius * view.scale), 0, 2 * Math.PI);
      mapCtx.setLineDash(t.moving ? [] : [4, 3]);
      mapCtx.lineWidth = 2.5;
      mapCtx.strokeStyle = COLOURS.track;
      mapCtx.stroke();
      mapCtx.setLineDash([]);
      if (!t.predicted || !t.predicted.length) return;
      mapCtx.beginPath();
      mapCtx.moveTo(px, py);
      t.predicted.forEach(([x, y]) => { const [qx, qy] = toCanvas(x, y); mapCtx.lineTo(qx, qy); });
      mapCtx.lineWidth = 2;
      mapCtx.stroke();
      const [ex, ey] = toCanvas(t.predicted[t.predicted.length - 1][0], t.predicted[t.predicted.length - 1][1]);
      mapCtx.beginPath();
      mapCtx.arc(ex, ey, 2.5, 0, 2 * Math.PI);
      mapCtx.fillStyle = COLOURS.track;
      mapCtx.fill();
    });
  }

  function drawObstacle(o) {
    const spec = o.spec;
    if (spec.type === "circle") {
      const [px, py] = toCanvas(spec.center[0], spec.center[1]);
      mapCtx.beginPath();
      mapCtx.arc(px, py, spec.radius * view.scale, 0, 2 * Math.PI);
    } else if (spec.type === "box") {
      tracePolygon(boxCorners(spec));
    } else if (spec.type === "polygon") {
      tracePolygon(spec.points);
    } else if (spec.type === "table") {
      tracePolygon(boxCorners(spec));  // the top's footprint; its legs are drawn below
    } else {
      return;
    }
    const isSelected = o.id === selected;
    if (isSelected) {
      mapCtx.fillStyle = "rgba(230, 126, 34, 0.30)";
      mapCtx.fill();
    }
    mapCtx.lineWidth = isSelected ? 3 : 1.5;
    mapCtx.strokeStyle = isSelected ? COLOURS.obstacleSelected : COLOURS.obstacle;
    mapCtx.stroke();
    if (spec.type === "table") {
      mapCtx.fillStyle = isSelected ? COLOURS.obstacleSelected : COLOURS.obstacle;
      tableLegs(spec).forEach((leg) => { tracePolygon(leg); mapCtx.fill(); });
    }
  }

  // The scale bar under the map's lower left corner: the shortest of SCALE_BAR_LENGTHS that is at
  // least SCALE_BAR_MIN_PX long at the map's scale.
  function drawScaleBar() {
    const bar = $("scale-bar");
    const metres = SCALE_BAR_LENGTHS.find((m) => m * view.scale >= SCALE_BAR_MIN_PX) || SCALE_BAR_LENGTHS[SCALE_BAR_LENGTHS.length - 1];
    const px = Math.round(metres * view.scale);
    bar.hidden = false;
    bar.dataset.metres = String(metres);
    $("scale-bar-line").style.width = px + "px";
    $("scale-bar-label").textContent = metres + " m";
  }

  function drawMap() {
    if (!map) return;
    layoutCanvas();
    const dpr = view.dpr || 1;
    mapCtx.setTransform(dpr, 0, 0, dpr, 0, 0);
    mapCtx.clearRect(0, 0, mapCanvas.width, mapCanvas.height);
    mapCtx.fillStyle = "rgb(140, 140, 140)";  // unknown, as the map's own unknown cells
    mapCtx.fillRect(0, 0, view.widthM * view.scale, view.heightM * view.scale);
    if (mapImage) {
      mapCtx.imageSmoothingEnabled = false;
      const [left, top] = toCanvas(map.origin[0], map.origin[1] + map.height * map.resolution);
      mapCtx.drawImage(mapImage, left, top, map.width * map.resolution * view.scale,
                       map.height * map.resolution * view.scale);
    }
    const truth = $("show-truth").checked;
    if (truth) {
      drawWalls();
      obstacles.forEach(drawObstacle);
    }

    if (state) {
      const path = state.path || [];
      if (path.length > 1) {
        mapCtx.beginPath();
        path.forEach(([x, y], i) => {
          const [px, py] = toCanvas(x, y);
          if (i === 0) mapCtx.moveTo(px, py); else mapCtx.lineTo(px, py);
        });
        mapCtx.lineWidth = 2;
        mapCtx.strokeStyle = COLOURS.path;
        mapCtx.stroke();
      }
      if (state.goal) {
        const [gx, gy] = toCanvas(state.goal[0], state.goal[1]);
        const r = 7;
        mapCtx.beginPath();
        mapCtx.moveTo(gx - r, gy - r); mapCtx.lineTo(gx + r, gy + r);
        mapCtx.moveTo(gx + r, gy - r); mapCtx.lineTo(gx - r, gy + r);
        mapCtx.lineWidth = 3;
        mapCtx.strokeStyle = COLOURS.goal;
        mapCtx.stroke();
        mapCtx.beginPath();
        mapCtx.arc(gx, gy, r + 3, 0, 2 * Math.PI);
        mapCtx.lineWidth = 1.5;
        mapCtx.stroke();
      }
      if (truth) drawMovers();
      if ($("show-tracks").checked) drawTracks(state.tracks || []);
      if (state.pose) {
        const p = state.pose;
        const [rx, ry] = toCanvas(p.x, p.y);
        const rr = Math.max(4, ROBOT_RADIUS * view.scale);
        mapCtx.beginPath();
        mapCtx.arc(rx, ry, rr, 0, 2 * Math.PI);
        mapCtx.fillStyle = COLOURS.robot;
        mapCtx.fill();
        mapCtx.lineWidth = 1.5;
        mapCtx.strokeStyle = "#ffffff";
        mapCtx.stroke();
        mapCtx.beginPath();
        mapCtx.moveTo(rx, ry);
        // heading: theta counter-clockwise from +x, canvas y points down
        mapCtx.lineTo(rx + Math.cos(p.theta) * rr * 1.8, ry - Math.sin(p.theta) * rr * 1.8);
        mapCtx.lineWidth = 3;
        mapCtx.strokeStyle = COLOURS.robotHeading;
        mapCtx.stroke();
      }
    }

    if (!state && truth) drawMovers();
    drawScaleBar();

    if (press && press.dragging) {
      const x = Math.min(press.x, press.cx), y = Math.min(press.y, press.cy);
      mapCtx.setLineDash([6, 4]);
      mapCtx.lineWidth = 2;
      mapCtx.strokeStyle = "#6a1b9a";
      mapCtx.strokeRect(x, y, Math.abs(press.cx - press.x), Math.abs(press.cy - press.y));
      mapCtx.setLineDash([]);
    }
  }

  // -- map, obstacles, scenarios -------------------------------------------------------------------
  let mapBusy = false;
  async function refreshMap() {
    if (mapBusy) return;
    mapBusy = true;
    try {
      const data = await api("GET", "/api/map");
      map = { resolution: data.resolution, origin: data.origin, width: data.width, height: data.height };
      mapImage = buildMapImage(data);
      requestDraw();
    } catch (error) {
      /* the next refresh tries again */
    } finally {
      mapBusy = false;
    }
  }

  async function refreshWorld() {
    try {
      world = await api("GET", "/api/world");
      movers = world.movers;
      requestDraw();
    } catch (error) {
      /* the next check tries again */
    }
  }

  // Walkers at MOVERS_MS while the world has some; else a slower look for edits (static_key).
  async function pollMovers() {
    try {
      const data = await api("GET", "/api/world/movers");
      if (!world || data.static_key !== world.static_key || data.scenario !== world.scenario) await refreshWorld();
      else { movers = data.movers; requestDraw(); }
    } catch (error) {
      /* the next poll tries again */
    }
    window.setTimeout(pollMovers, movers.length ? MOVERS_MS : WORLD_CHECK_MS);
  }

  async function refreshObstacles() {
    try {
      obstacles = await api("GET", "/api/obstacles");
      if (selected !== null && !obstacles.some((o) => o.id === selected)) select(null);
      requestDraw();
    } catch (error) {
      /* the next refresh tries again */
    }
  }

  async function loadScenarios() {
    try {
      const names = await api("GET", "/api/scenarios");
      const box = $("scenario");
      box.innerHTML = "";
      names.forEach((name) => {
        const option = document.createElement("option");
        option.value = name;
        option.textContent = name;
        box.appendChild(option);
      });
      if (state && state.scenario) box.value = state.scenario;
    } catch (error) {
      notify("Cannot list the scenarios: " + error.message, "error");
    }
  }

  function select(id) {
    selected = id;
    $("delete").disabled = selected === null;
    requestDraw();
  }

  // -- mouse on the map ----------------------------------------------------------------------------
  mapCanvas.addEventListener("mousedown", (event) => {
    if (!map || event.button !== 0) return;
    const [x, y] = eventPixels(event);
    press = { x: x, y: y, cx: x, cy: y, dragging: false };
    event.preventDefault();
  });

  mapCanvas.addEventListener("mousemove", (event) => {
    if (!map) return;
    const [x, y] = eventPixels(event);
    const [wx, wy] = toWorld(x, y);
    $("cursor").textContent = "x " + wx.toFixed(2) + " m, y " + wy.toFixed(2) + " m";
    if (!press) return;
    press.cx = x;
    press.cy = y;
    if (!press.dragging && Math.hypot(x - press.x, y - press.y) > DRAG_PIXELS) press.dragging = true;
    if (press.dragging) requestDraw();
  });

  mapCanvas.addEventListener("mouseleave", () => { $("cursor").textContent = ""; });

  window.addEventListener("mouseup", async (event) => {
    if (!press) return;
    const p = press;
    press = null;
    const [x, y] = eventPixels(event);
    p.cx = x; p.cy = y;
    if (!p.dragging && Math.hypot(x - p.x, y - p.y) > DRAG_PIXELS) p.dragging = true;
    if (p.dragging) {
      requestDraw();
      const [x0, y0] = toWorld(p.x, p.y);
      const [x1, y1] = toWorld(p.cx, p.cy);
      const w = Math.abs(x1 - x0), h = Math.abs(y1 - y0);
      const body = Object.assign({ type: "box", center: [round3((x0 + x1) / 2), round3((y0 + y1) / 2)],
        size: [round3(w), round3(h)] }, NEW_BOX);
      const made = await command("Adding a " + w.toFixed(2) + " x " + h.toFixed(2) + " m box", "POST", "/api/obstacles", body);
      if (made) {
        await refreshObstacles();
        select(made.id);
        notify("Added box obstacle " + made.id + " (" + w.toFixed(2) + " x " + h.toFixed(2) + " m)", "ok");
      }
      return;
    }
    if (event.target !== mapCanvas) return;
    const [wx, wy] = toWorld(p.x, p.y);
    const hit = obstacleAt(wx, wy);
    if (hit !== null) {
      select(hit);
      const o = obstacles.find((item) => item.id === hit);
      notify("Selected obstacle " + hit + (o ? " (" + o.spec.type + ")" : "") + ": press Delete to remove it", "");
      return;
    }
    select(null);
    const done = await command("Setting the goal " + point([wx, wy]), "POST", "/api/goal",
      { x: round3(wx), y: round3(wy) });
    if (done) onState(done, false);
  });

  function round3(v) { return Math.round(v * 1000) / 1000; }

  async function deleteSelected() {
    if (selected === null) return;
    const id = selected;
    const done = await command("Deleting obstacle " + id, "DELETE", "/api/obstacles/" + id, undefined, "Deleted obstacle " + id);
    if (done) select(null);
    await refreshObstacles();
  }

  document.addEventListener("keydown", (event) => {
    const tag = (event.target && event.target.tagName) || "";
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA") return;
    if (event.key === "Delete" || event.key === "Backspace") {
      if (selected !== null) { event.preventDefault(); deleteSelected(); }
    } else if (event.key === "Escape") {
      select(null);
    }
  });

  // -- buttons -------------------------------------------------------------------------------------
  $("explore").addEventListener("click", async () => {
    const s = await command("Explore", "POST", "/api/explore");
    if (s) onState(s, false);
  });
  $("stop").addEventListener("click", async () => {
    const s = await command("Stop", "POST", "/api/stop");
    if (s) onState(s, false);
  });
  $("reset").addEventListener("click", async () => {
    const name = $("scenario").value;
    if (!name) return;
    notify("Resetting to " + name + "\u2026", "");
    $("reset").disabled = true;
    const s = await command("Reset to " + name, "POST", "/api/reset", { scenario: name });
    $("reset").disabled = false;
    if (s) {
      select(null);
      coverage = [];
      state = null;
      onState(s);
      await Promise.all([refreshMap(), refreshObstacles(), refreshWorld()]);
    }
  });
  $("pause").addEventListener("click", async () => {
    const running = state ? !state.running : false;
    const s = await command(running ? "Resume" : "Pause", "POST", "/api/sim", { running: running });
    if (s) onState(s, false);
  });
  $("speed").addEventListener("change", async () => {
    const speed = parseFloat($("speed").value);
    const s = await command("Speed " + speed + "\u00d7", "POST", "/api/sim", { speed: speed }, "Speed " + speed + "\u00d7");
    if (s) onState(s, false);
  });
  $("delete").addEventListener("click", deleteSelected);

  // -- state, metrics, coverage --------------------------------------------------------------------
  function num(value, digits) {
    if (typeof value === "number") return value.toFixed(digits);
    if (value === null || value === undefined) return "\u2013";
    return String(value);
  }
  function percent(value) {
    return typeof value === "number" ? (100 * value).toFixed(1) + " %" : num(value, 1);
  }

  function renderMetrics(s) {
    const m = s.metrics || {};
    const rows = [
      ["scenario", s.scenario + " (seed " + s.seed + ")"],
      ["mode / status", s.mode + " / " + s.status],
      ["running", s.running ? "yes (" + s.speed + "\u00d7)" : "paused"],
      ["sim time", num(s.time, 1) + " s"],
      ["real-time factor", num(m.real_time_factor, 2) + "\u00d7"],
      ["explored", percent(m.explored_fraction)],
      ["map accuracy", percent(m.map_accuracy)],
      ["false free / obstacle", num(m.false_free_cells, 0) + " / " + num(m.false_obstacle_cells, 0)],
      ["collisions", num(s.collisions, 0)],
      ["distance travelled", num(m.distance_travelled, 2) + " m"],
      ["distance remaining", num(s.distance_remaining, 2) + " m"],
      ["stereo density", percent(m.stereo_density)],
      ["frames", num(s.frames, 0)],
    ];
    if (s.error) rows.push(["error", s.error]);
    const dl = $("metrics");
    dl.innerHTML = "";
    rows.forEach(([k, v]) => {
      const dt = document.createElement("dt");
      dt.textContent = k;
      const dd = document.createElement("dd");
      dd.textContent = v;
      if (k === "error") dd.style.color = "var(--danger)";
      dl.appendChild(dt);
      dl.appendChild(dd);
    });
  }

  function addCoverage(s) {
    const key = s.scenario + "/" + s.seed;
    const f = s.metrics ? s.metrics.explored_fraction : undefined;
    if (key !== coverageKey) { coverage = []; coverageKey = key; }
    if (typeof f !== "number" || typeof s.time !== "number") return;
    const last = coverage[coverage.length - 1];
    if (last && s.time < last[0]) coverage = [];  // a reset restarted the clock
    const prev = coverage[coverage.length - 1];
    if (prev && s.time - prev[0] < 0.25 && prev[1] === f) return;
    coverage.push([s.time, f]);
    if (coverage.length > MAX_COVERAGE_POINTS) coverage = coverage.filter((_, i) => i % 2 === 0);
  }

  function drawCoverage() {
    const dpr = window.devicePixelRatio || 1;
    const w = covCanvas.clientWidth, h = covCanvas.clientHeight;
    if (covCanvas.width !== Math.round(w * dpr) || covCanvas.height !== Math.round(h * dpr)) {
      covCanvas.width = Math.round(w * dpr);
      covCanvas.height = Math.round(h * dpr);
    }
    const ctx = covCtx;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const left = 38, right = 10, top = 8, bottom = 22;
    const pw = w - left - right, ph = h - top - bottom;
    const tMax = Math.max(10, coverage.length ? coverage[coverage.length - 1][0] : 0);
    const tMin = coverage.length ? Math.min(coverage[0][0], tMax - 1) : 0;
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillStyle = "#5f6b7a";
    ctx.strokeStyle = "#e3e6ea";
    ctx.lineWidth = 1;
    for (let i = 0; i <= 4; i++) {
      const y = top + ph - (ph * i) / 4;
      ctx.beginPath(); ctx.moveTo(left, y); ctx.lineTo(left + pw, y); ctx.stroke();
      ctx.fillText((25 * i) + "%", 4, y + 4);
    }
    ctx.fillText(tMin.toFixed(0) + " s", left, h - 6);
    const endLabel = tMax.toFixed(0) + " s";
    ctx.fillText(endLabel, left + pw - ctx.measureText(endLabel).width, h - 6);
    ctx.strokeStyle = "#9aa3af";
    ctx.strokeRect(left, top, pw, ph);
    if (coverage.length < 1) return;
    ctx.beginPath();
    coverage.forEach(([t, f], i) => {
      const x = left + ((t - tMin) / (tMax - tMin)) * pw;
      const y = top + ph - Math.max(0, Math.min(1, f)) * ph;
      if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
    });
    ctx.strokeStyle = "#2463c9";
    ctx.lineWidth = 2;
    ctx.stroke();
  }

  // ``ordered``: from the stream or polling (in order, so a clock going back means a reset); a
  // command's answer may be older than the last streamed state and is then dropped.
  function onState(s, ordered) {
    if (!s || typeof s !== "object") return;
    if (ordered === false && state && state.scenario === s.scenario && state.seed === s.seed && s.time < state.time) {
      return;
    }
    const scenarioChanged = !state || state.scenario !== s.scenario || state.seed !== s.seed || s.time < state.time;
    state = s;
    $("pause").textContent = s.running ? "Pause" : "Resume";
    const speedBox = $("speed");
    if (document.activeElement !== speedBox) {
      const value = String(s.speed);
      if (![...speedBox.options].some((o) => o.value === value)) {
        const option = document.createElement("option");
        option.value = value;
        option.textContent = value + "\u00d7";
        speedBox.appendChild(option);
      }
      speedBox.value = value;
    }
    const scenarioBox = $("scenario");
    if (scenarioChanged && document.activeElement !== scenarioBox && scenarioBox.options.length) {
      scenarioBox.value = s.scenario;
    }
    if (scenarioChanged) { refreshMap(); refreshObstacles(); refreshWorld(); }
    renderStatus();
    renderMetrics(s);
    addCoverage(s);
    drawCoverage();
    requestDraw();
  }

  // -- stream with polling fallback ----------------------------------------------------------------
  let socket = null;
  let pollTimer = null;
  let reconnectTimer = null;

  function setConnection(text, kind) {
    const el = $("connection");
    el.textContent = text;
    el.className = "connection " + kind;
  }

  function startPolling() {
    if (pollTimer !== null) return;
    setConnection("polling /api/state", "polling");
    const poll = async () => {
      try {
        onState(await api("GET", "/api/state"));
      } catch (error) {
        setConnection("server unreachable", "polling");
      }
    };
    poll();
    pollTimer = window.setInterval(poll, POLL_MS);
    if (reconnectTimer === null) {
      reconnectTimer = window.setInterval(() => { if (!socket) connect(); }, RECONNECT_MS);
    }
  }

  function stopPolling() {
    if (pollTimer !== null) { window.clearInterval(pollTimer); pollTimer = null; }
    if (reconnectTimer !== null) { window.clearInterval(reconnectTimer); reconnectTimer = null; }
  }

  function connect() {
    let ws;
    try {
      const scheme = window.location.protocol === "https:" ? "wss:" : "ws:";
      ws = new WebSocket(scheme + "//" + window.location.host + "/api/stream");
    } catch (error) {
      startPolling();
      return;
    }
    socket = ws;
    ws.onopen = () => { stopPolling(); setConnection("live stream", "live"); };
    ws.onmessage = (event) => {
      try { onState(JSON.parse(event.data)); } catch (error) { /* skip a bad message */ }
    };
    ws.onclose = () => { if (socket === ws) socket = null; startPolling(); };
    ws.onerror = () => { /* onclose follows */ };
  }

  // -- live images ---------------------------------------------------------------------------------
  function refreshImages() {
    document.querySelectorAll(".image-grid img").forEach((img) => {
      if (img.dataset.loading === "1") return;  // do not pile up requests on a slow server
      img.dataset.loading = "1";
      const done = () => { img.dataset.loading = "0"; };
      img.onload = done;
      img.onerror = done;
      img.src = "/api/images/" + img.dataset.name + ".png?t=" + Date.now();
    });
  }

  // -- the viser view ------------------------------------------------------------------------------
  // The server says on which port viser listens (GET /api/viewer); it is on this same host.
  // The frame is made when its panel first comes into view: viser's WebGL is the page's heaviest
  // part (on a machine without a GPU its software rendering can hold the page for seconds), and a
  // user who only drives from the map should not pay for it.
  function embedViewerWhenSeen() {
    const holder = document.getElementById("viser");
    if (!("IntersectionObserver" in window)) { embedViewer(); return; }
    const observer = new IntersectionObserver((entries) => {
      if (entries.some((entry) => entry.isIntersecting)) {
        observer.disconnect();
        embedViewer();
      }
    });
    observer.observe(holder);
  }

  async function embedViewer() {
    const holder = document.getElementById("viser");
    try {
      const response = await fetch("/api/viewer");
      const info = await response.json();
      if (!response.ok || info.viser_port === null || info.viser_port === undefined) {
        holder.textContent = "This server runs without the viser view (spinoza serve --viser-port N starts it).";
        return;
      }
      const url = window.location.protocol + "//" + window.location.hostname + ":" + info.viser_port + "/";
      const frame = document.createElement("iframe");
      frame.id = "viser-frame";
      frame.title = "viser 3-D view";
      frame.src = url;
      holder.replaceChildren(frame);
      holder.className = "viser-embed";
      const link = document.getElementById("viser-link");
      link.href = url;
      link.hidden = false;
    } catch (error) {
      holder.textContent = "The viser view is not reachable: " + error;
    }
  }

  // -- start ---------------------------------------------------------------------------------------
  window.addEventListener("resize", () => { requestDraw(); drawCoverage(); });
  setStatus("Connecting\u2026", "");
  loadScenarios();
  refreshMap();
  refreshObstacles();
  pollMovers();
  connect();
  refreshImages();
  embedViewerWhenSeen();
  window.setInterval(refreshMap, MAP_MS);
  window.setInterval(refreshObstacles, OBSTACLES_MS);
  window.setInterval(refreshImages, IMAGES_MS);
  window.setInterval(renderStatus, 1000);  // a notice expires even when the state does not change
  $("show-truth").addEventListener("change", requestDraw);
  $("show-tracks").addEventListener("change", requestDraw);
  // for tests: the status line's wording, what the map last drew of the true world, the last state,
  // and drawing a given state (as if the stream had sent it)
  window.spinozaDashboard = {
    describe: describe, world: () => world, movers: () => movers,
    view: () => (view ? { x0: view.x0, y0: view.y0, widthM: view.widthM, heightM: view.heightM } : null),
    state: () => state, showState: (s) => onState(s, true),
  };
  drawCoverage();
})();

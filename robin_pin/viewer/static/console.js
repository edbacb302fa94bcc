// The ROBIN console page: the live MeshCat scene, the JOG's numbers and warnings, and the
// JOG from this page (keys, press-and-hold buttons, a gamepad). Plain script, no build step.
// The protocol is described in robin_pin/viewer/console.py.
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  const SVG = "http://www.w3.org/2000/svg";
  const KEY_NAMES = {
    ArrowUp: "up", ArrowDown: "down", ArrowLeft: "left", ArrowRight: "right",
    Escape: "esc", " ": " ",
  };
  // the gamepad (standard mapping): the dead-man button, the latched stop, take control
  const DEAD_MAN = 4; // LB / L1
  const STOP_BUTTON = 1; // B / circle
  const TAKE_BUTTON = 9; // Start
  const DEAD_ZONE = 0.15;
  const STALE = 1000; // [ms] without a state message: say so
  const TRAIL = 400; // probe positions kept on the sheet

  // ------------------------------------------------------------------ the scene

  const pane = $("meshcat-pane");
  const viewer = new MeshCat.Viewer(pane);
  window.viewer = viewer; // as on meshcat's own page
  const setPaneSize = viewer.set_3d_pane_size.bind(viewer);
  // meshcat sizes its canvas to the window's height: here it fills its pane
  viewer.set_3d_pane_size = (w, h) =>
    setPaneSize(w === undefined ? pane.clientWidth : w, h === undefined ? pane.clientHeight : h);
  new ResizeObserver(() => { viewer.set_3d_pane_size(); drawSheet(); }).observe(pane);

  const ui = {
    page: 0, // this page's number (from the server's hello)
    setup: null,
    state: null,
    lastState: 0,
    ended: null, // why the page no longer works
    opened: false,
    trail: [],
  };
  window.robinConsole = ui; // for tests and curious operators

  // ------------------------------------------------------------------ the socket

  const token = new URLSearchParams(location.search).get("token") || "";
  const socket = new WebSocket(
    `ws://${location.host}/console/socket?token=${encodeURIComponent(token)}`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => { ui.opened = true; };
  socket.onmessage = (event) => {
    if (typeof event.data !== "string") {
      viewer.handle_command_bytearray(new Uint8Array(event.data));
      return;
    }
    const message = JSON.parse(event.data);
    if (message.type === "hello") {
      ui.page = message.page;
      if (!message.console) setLink("", "no JOG in this program");
    } else if (message.type === "setup") {
      ui.setup = message;
      configure();
    } else if (message.type === "state") {
      if (ui.state && ui.state.resets !== message.resets) ui.trail = []; // back at the start
      ui.state = message;
      ui.lastState = performance.now();
      render();
    }
  };
  socket.onclose = (event) => {
    if (event.code === 1001) end("ended", event.reason || "the program ended");
    else if (!ui.opened) end("refused", "the page could not connect to the program");
    else end("lost", "the connection to the program was lost");
  };

  function send(message) {
    if (socket.readyState === WebSocket.OPEN && !ui.ended) socket.send(JSON.stringify(message));
  }

  function mine() {
    // the input of this page that holds control: "page", "gamepad" or null
    const holder = ui.state ? ui.state.holder : null;
    if (holder === `page ${ui.page}`) return "page";
    if (holder === `gamepad ${ui.page}`) return "gamepad";
    return null;
  }

  function sendKey(key, input) {
    send({ type: "key", input: input || mine() || "page", key });
  }

  // ------------------------------------------------------------------ inputs

  const held = new Map(); // keyboard: event.code -> key name
  const pressed = new Set(); // on-screen buttons: key names
  let moving = false; // the last command sent was not zero
  let padButtons = [];

  function bindings() {
    const out = {};
    if (!ui.setup || !ui.state) return out;
    ui.setup.modes[ui.state.mode].axes.forEach((axis, i) => {
      axis.plus.forEach((key) => { out[key] = [i, 1]; });
      axis.minus.forEach((key) => { out[key] = [i, -1]; });
    });
    return out;
  }

  function axisCount() {
    return ui.setup && ui.state ? ui.setup.modes[ui.state.mode].axes.length : 0;
  }

  function keyAxes() {
    const map = bindings();
    const values = new Array(axisCount()).fill(0);
    for (const key of [...held.values(), ...pressed]) {
      if (key in map) values[map[key][0]] += map[key][1];
    }
    return values.map(Math.sign);
  }

  function gamepad() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const pad of pads) if (pad && pad.connected) return pad;
    return null;
  }

  function isPressed(pad, i) {
    const button = pad.buttons[i];
    return Boolean(button && (button.pressed || button.value > 0.5));
  }

  function padAxes(pad) {
    const values = new Array(axisCount()).fill(0);
    if (!pad || !isPressed(pad, DEAD_MAN)) return values;
    const stick = (i) => {
      const v = pad.axes[i] || 0;
      return Math.abs(v) < DEAD_ZONE ? 0 : Math.sign(v) * (Math.abs(v) - DEAD_ZONE) / (1 - DEAD_ZONE);
    };
    const value = (i) => (pad.buttons[i] ? pad.buttons[i].value : 0);
    // left stick: the first two axes (l, z); right stick: h (up) and alpha (left = +);
    // triggers and the d-pad: the fifth and sixth axes of the 5- and 6-axis modes
    const all = [stick(0), -stick(1), -stick(3), -stick(2), value(7) - value(6), value(12) - value(13)];
    return values.map((_, i) => Math.max(-1, Math.min(1, all[i])));
  }

  function pollGamepadButtons(pad) {
    const now = pad ? pad.buttons.map((_, i) => isPressed(pad, i)) : [];
    const edge = (i) => now[i] && !padButtons[i];
    if (edge(STOP_BUTTON)) sendKey("esc", "gamepad");
    if (edge(TAKE_BUTTON)) sendKey("c", "gamepad");
    padButtons = now;
    const text = pad
      ? `gamepad: ${pad.id.slice(0, 40)} - hold LB (dead-man) and move the sticks; B: stop; ` +
        `Start: take control${isPressed(pad, DEAD_MAN) ? " - dead-man held" : ""}`
      : "gamepad: none (press a button on it to wake it)";
    if ($("gamepad").textContent !== text) $("gamepad").textContent = text;
    $("take-gamepad").hidden = !pad;
  }

  // the heartbeat: the command of this page's input that holds control, while it is not
  // zero, and once when it becomes zero; nothing while the tab is hidden
  function beat() {
    if (!ui.setup || !ui.state || ui.ended) return;
    const pad = gamepad();
    pollGamepadButtons(pad);
    const input = mine();
    if (input === null) { moving = false; return; }
    let axes = input === "page" ? keyAxes() : padAxes(pad);
    if (document.hidden) axes = axes.map(() => 0);
    const now = axes.some((v) => v !== 0);
    if (now || moving) send({ type: "jog", input, mode: ui.state.mode, axes });
    moving = now;
  }

  function releaseAll() {
    held.clear();
    pressed.clear();
    document.querySelectorAll("button.held").forEach((b) => b.classList.remove("held"));
    beat();
  }

  function keyName(event) {
    if (event.ctrlKey || event.metaKey || event.altKey) return null;
    if (event.key in KEY_NAMES) return KEY_NAMES[event.key];
    return event.key.length === 1 ? event.key : null;
  }

  window.addEventListener("keydown", (event) => {
    const name = keyName(event);
    if (name === null || !ui.setup || ui.ended) return;
    if (name in bindings()) {
      event.preventDefault();
      if (!event.repeat) { held.set(event.code, name); beat(); }
    } else if (name in ui.setup.actions && name !== "?") {
      event.preventDefault();
      if (name === " " || name === "esc" || name === "c") releaseAll(); // held keys: anew
      if (!event.repeat) sendKey(name, name === "c" ? "page" : undefined);
    }
  });
  window.addEventListener("keyup", (event) => {
    if (held.delete(event.code)) beat();
    if (event.key === " ") event.preventDefault(); // not a click of the focused button
  });
  window.addEventListener("blur", releaseAll);
  document.addEventListener("visibilitychange", () => { if (document.hidden) releaseAll(); });

  function holdButton(button, key) {
    const release = () => {
      if (pressed.delete(key)) { button.classList.remove("held"); beat(); }
    };
    button.addEventListener("pointerdown", (event) => {
      event.preventDefault();
      if (button.disabled) return;
      button.setPointerCapture(event.pointerId);
      pressed.add(key);
      button.classList.add("held");
      beat();
    });
    for (const kind of ["pointerup", "pointercancel", "lostpointercapture"]) {
      button.addEventListener(kind, release);
    }
    button.addEventListener("contextmenu", (event) => event.preventDefault());
  }

  document.querySelectorAll("#pad .row button").forEach((button) => {
    button.addEventListener("click", () => { sendKey(button.dataset.key); button.blur(); });
  });
  $("stop").addEventListener("click", () => { sendKey("esc"); releaseAll(); });
  $("enable").addEventListener("click", () => sendKey("u"));
  $("take-page").addEventListener("click", () => { releaseAll(); sendKey("c", "page"); });
  $("take-gamepad").addEventListener("click", () => { releaseAll(); sendKey("c", "gamepad"); });

  // ------------------------------------------------------------------ display

  const KEY_LABELS = { up: "\u2191", down: "\u2193", left: "\u2190", right: "\u2192" };
  const keyLabel = (key) => KEY_LABELS[key] || key;
  const mm = (v) => (v === null ? "-" : (1000 * v).toFixed(1));
  const deg = (v) => (v === null ? "-" : ((180 / Math.PI) * v).toFixed(2));

  function setLink(kind, text) {
    const link = $("link");
    link.className = `link ${kind}`;
    link.textContent = text;
  }

  let heartbeat = null;
  function configure() {
    const setup = ui.setup;
    if (heartbeat === null) heartbeat = setInterval(beat, 1000 * setup.heartbeat);
    $("scenario").textContent = `scenario ${setup.scenario}`;
    setLink("live", "live");
    buildLabels();
    drawSheet();
  }

  let padMode = null;
  function buildPad() {
    const mode = ui.state.mode;
    if (mode === padMode) return;
    padMode = mode;
    pressed.clear();
    const box = $("axes");
    box.replaceChildren();
    for (const axis of ui.setup.modes[mode].axes) {
      const group = document.createElement("div");
      group.className = "axis";
      const label = document.createElement("span");
      label.textContent = axis.label;
      label.title = axis.description;
      for (const [sign, keys] of [["-", axis.minus], ["+", axis.plus]]) {
        const button = document.createElement("button");
        button.type = "button";
        button.dataset.jog = keys[0];
        button.title = `${axis.label} ${sign}: hold (key ${keys.map(keyLabel).join(", ")})`;
        button.innerHTML = `${sign} <small>${keyLabel(keys[0])}</small>`;
        holdButton(button, keys[0]);
        if (sign === "+") group.append(label);
        group.append(button);
      }
      box.append(group);
    }
  }

  function describeHolder(holder) {
    if (holder === null) return "nobody";
    if (holder === `page ${ui.page}`) return "this page";
    if (holder === `gamepad ${ui.page}`) return "this page's gamepad";
    return holder;
  }

  function render() {
    const s = ui.state;
    const setup = ui.setup;
    if (!setup) return;
    buildPad();
    const names = ["l", "z", "h", "alpha", "tilt"];
    names.forEach((name, i) => {
      const v = s.coordinates[i];
      $(`v-${name}`).textContent = i < 3 ? mm(v) : deg(v);
    });
    const frames = [...new Set(s.frames)];
    $("frames").textContent = frames.length ? `(${frames.join(", ")})` : "";
    const keys = setup.modes[s.mode];
    $("mode").textContent = `${keys.tag}`;
    $("mode").title = keys.title;
    $("speed").textContent = `x${s.speed}`;
    $("null-space").textContent = s.null_space === null ? "-" : s.null_space ? "on" : "off";
    $("jog").textContent = s.jog;
    $("command").innerHTML = "command " + keys.axes.map((axis, i) => {
      const v = s.command[i] || 0;
      const [value, unit] = axis.unit === "m/s"
        ? [(1000 * v).toFixed(1), "mm/s"] : [((180 / Math.PI) * v).toFixed(1), "deg/s"];
      return `${axis.label} <b>${v >= 0 ? "+" : ""}${value}</b> ${unit}`;
    }).join(", ");
    // control and the latch
    const me = mine();
    $("holder").textContent = describeHolder(s.holder);
    $("take-page").disabled = me === "page";
    $("take-gamepad").disabled = me === "gamepad";
    $("enable").hidden = s.latched === null;
    $("enable").disabled = me === null;
    const latch = $("latch");
    latch.hidden = s.latched === null;
    if (s.latched !== null) {
      latch.textContent = `STOPPED - latched by ${describeHolder(s.latched)}; ` +
        (me ? "Re-enable (u) to jog again" : `${describeHolder(s.holder)} can re-enable`);
    }
    const jogging = me === "page";
    document.querySelectorAll("#axes button").forEach((b) => { b.disabled = !jogging; });
    document.querySelectorAll("#pad .row button").forEach((b) => {
      b.disabled = me === null;
    });
    // warnings, with the terminal's words
    const box = $("warnings");
    box.replaceChildren();
    for (const warning of s.warnings) {
      const chip = document.createElement("div");
      chip.className = `chip ${warning.level}`;
      const word = document.createElement("code");
      word.textContent = warning.word;
      const text = document.createElement("span");
      text.textContent = warning.text;
      chip.title = `${warning.word}: ${warning.text}`;
      chip.append(word, text);
      box.append(chip);
    }
    $("line").textContent = s.line;
    // the developed view
    if (s.probe && s.probe[0] !== null) {
      const last = ui.trail[ui.trail.length - 1];
      if (!last || last[0] !== s.probe[0] || last[1] !== s.probe[1]) ui.trail.push(s.probe);
      if (ui.trail.length > TRAIL) ui.trail.shift();
    }
    // the panel above the sheet changed its height: the sheet fits again
    if (frame && Math.abs(sheet.getBoundingClientRect().top - frame.top) > 2) drawSheet();
    else drawMarkers();
  }

  setInterval(() => {
    if (ui.ended || !ui.setup) return;
    const age = performance.now() - ui.lastState;
    if (age > STALE) setLink("stale", `no data from the program for ${(age / 1000).toFixed(0)} s`);
    else setLink("live", "live");
  }, 250);

  function end(kind, reason) {
    if (ui.ended) return;
    ui.ended = kind;
    held.clear();
    pressed.clear();
    const title = { ended: "Program ended", lost: "Disconnected", refused: "Not connected" }[kind];
    $("banner-title").textContent = title;
    $("banner-text").textContent = `${reason[0].toUpperCase()}${reason.slice(1)}. ` +
      "Nothing is jogged from this page any more; start the program again to go on.";
    $("banner").hidden = false;
    setLink("gone", title.toLowerCase());
    document.querySelectorAll("button").forEach((b) => { b.disabled = true; });
  }

  // ------------------------------------------------------------------ 3D labels

  const labelNodes = [];
  function sceneObject(path) {
    let node = viewer.scene_tree;
    for (const name of path) {
      node = node.children[name];
      if (!node) return null;
    }
    return node.object;
  }

  function buildLabels() {
    const box = $("labels");
    box.replaceChildren();
    labelNodes.length = 0;
    ui.setup.scene.inlets.forEach((inlet, j) => {
      const div = document.createElement("div");
      div.textContent = inlet.name;
      box.append(div);
      labelNodes.push({ div, path: ["meshcat", "robin", "obstacles", String(j), "branch", "<object>"],
        tip: (object) => [0, object.geometry.parameters.height / 2, 0] });
    });
    const div = document.createElement("div");
    div.className = "sheet";
    div.textContent = "developed view (l, z)";
    box.append(div);
    labelNodes.push({ div, path: ["meshcat", "robin", "sheet", "surface", "<object>"],
      tip: (object) => [0, 0, object.geometry.parameters.depth / 2] });
  }

  function placeLabels() {
    requestAnimationFrame(placeLabels);
    const THREE = MeshCat.THREE;
    const width = pane.clientWidth;
    const height = pane.clientHeight;
    for (const label of labelNodes) {
      const object = sceneObject(label.path);
      if (!object || object.type !== "Mesh") { label.div.hidden = true; continue; }
      const point = new THREE.Vector3(...label.tip(object));
      object.localToWorld(point);
      point.project(viewer.camera);
      label.div.hidden = point.z > 1 || Math.abs(point.x) > 1 || Math.abs(point.y) > 1;
      const x = ((point.x + 1) / 2) * width;
      const y = ((1 - point.y) / 2) * height;
      const transform = `translate(${x.toFixed(0)}px, ${(y - 22).toFixed(0)}px) translateX(-50%)`;
      if (label.div.style.transform !== transform) label.div.style.transform = transform;
    }
  }
  requestAnimationFrame(placeLabels);

  // ------------------------------------------------------------------ the developed view

  const sheet = $("sheet");
  let frame = null; // the sheet's mapping from (l, z) [m] to pixels

  function element(name, attributes, parent) {
    const node = document.createElementNS(SVG, name);
    for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
    if (parent) parent.append(node);
    return node;
  }

  function niceStep(range, count) {
    const raw = range / count;
    const power = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * power >= raw) return m * power;
    return 10 * power;
  }

  function drawSheet() {
    if (!ui.setup) return;
    const scene = ui.setup.scene;
    const R = scene.radius;
    const [zMin, zMax] = scene.z_range;
    const lMin = -Math.PI * R;
    const lMax = Math.PI * R;
    const width = Math.max(sheet.parentElement.clientWidth, 200);
    const gauge = 64; // the h gauge on the right
    const left = 46;
    const bottom = 34;
    const top = 6;
    // as wide as the side panel, as high as what is left of it (at least 200 px)
    const side = $("side");
    const room = side.getBoundingClientRect().bottom - sheet.getBoundingClientRect().top - 12;
    const scale = Math.min((width - left - gauge - 10) / (lMax - lMin),
      Math.max(room - top - bottom, 200) / (zMax - zMin));
    const height = Math.round(top + (zMax - zMin) * scale + bottom);
    sheet.setAttribute("width", width);
    sheet.setAttribute("height", height);
    sheet.replaceChildren();
    const x = (l) => left + (l - lMin) * scale;
    const y = (z) => top + (zMax - z) * scale;
    frame = { x, y, scale, R, lMin, lMax, zMin, zMax, top: sheet.getBoundingClientRect().top };
    element("clipPath", { id: "clip" }, sheet).append(element("rect", {
      x: x(lMin), y: y(zMax), width: (lMax - lMin) * scale, height: (zMax - zMin) * scale }));
    element("rect", { x: x(lMin), y: y(zMax), width: (lMax - lMin) * scale,
      height: (zMax - zMin) * scale, fill: "#ddefd6", stroke: "#55605a" }, sheet);
    // ticks in mm, a faint grid, the quarter lines of the 3D sheet
    const lStep = niceStep(1000 * (lMax - lMin), 6) / 1000;
    const zStep = niceStep(1000 * (zMax - zMin), 7) / 1000;
    for (let l = Math.ceil(lMin / lStep) * lStep; l <= lMax + 1e-9; l += lStep) {
      element("line", { x1: x(l), x2: x(l), y1: y(zMin), y2: y(zMax), stroke: "#b9cdb2",
        "stroke-width": 0.5 }, sheet);
      element("line", { x1: x(l), x2: x(l), y1: y(zMin), y2: y(zMin) + 5, stroke: "#55605a" }, sheet);
      element("text", { x: x(l), y: y(zMin) + 16, "text-anchor": "middle" }, sheet)
        .textContent = (1000 * l).toFixed(0);
    }
    for (let z = Math.ceil(zMin / zStep) * zStep; z <= zMax + 1e-9; z += zStep) {
      element("line", { x1: x(lMin), x2: x(lMax), y1: y(z), y2: y(z), stroke: "#b9cdb2",
        "stroke-width": 0.5 }, sheet);
      element("line", { x1: x(lMin) - 5, x2: x(lMin), y1: y(z), y2: y(z), stroke: "#55605a" }, sheet);
      element("text", { x: x(lMin) - 7, y: y(z) + 4, "text-anchor": "end" }, sheet)
        .textContent = (1000 * z).toFixed(0);
    }
    for (const l of [-0.5 * Math.PI * R, 0, 0.5 * Math.PI * R]) {
      element("line", { x1: x(l), x2: x(l), y1: y(zMin), y2: y(zMax), stroke: "#55605a",
        "stroke-width": 0.8 }, sheet);
    }
    element("text", { x: x(0), y: height - 4, "text-anchor": "middle", class: "title" }, sheet)
      .textContent = "l [mm] (arc length round the pipe)";
    element("text", { x: 11, y: y(0.5 * (zMin + zMax)), "text-anchor": "middle", class: "title",
      transform: `rotate(-90 11 ${y(0.5 * (zMin + zMax))})` }, sheet).textContent = "z [mm]";
    // the inlets, with their copies one turn away, clipped to the sheet
    const inlets = element("g", { "clip-path": "url(#clip)" }, sheet);
    scene.inlets.forEach((inlet, j) => {
      for (const shift of [-2 * Math.PI * R, 0, 2 * Math.PI * R]) {
        element("circle", { cx: x(inlet.l + shift), cy: y(inlet.z), r: inlet.radius * scale,
          fill: "#d3c2e3", stroke: "#7b3fa0", "stroke-width": 2, class: `inlet-${j}` }, inlets);
      }
      element("text", { x: x(inlet.l) + inlet.radius * scale + 3, y: y(inlet.z) - inlet.radius * scale,
        class: "inlet-name" }, inlets).textContent = inlet.name;
    });
    element("g", { id: "markers", "clip-path": "url(#clip)" }, sheet);
    // the h gauge with the h* band
    const g0 = x(lMax) + 26;
    const hMax = Math.max(2.5 * scene.h_star, 0.05);
    const gy = (h) => y(zMin) - (h / hMax) * (y(zMin) - y(zMax));
    frame.gauge = { x: g0, y: gy, hMax };
    element("rect", { x: g0 - 6, y: gy(hMax), width: 12, height: gy(0) - gy(hMax), fill: "#f1f3f5",
      stroke: "#8a949e" }, sheet);
    element("rect", { x: g0 - 9, y: gy(scene.h_star) - 2, width: 18, height: 4, fill: "#5cbf6e" }, sheet);
    element("text", { x: g0 + 12, y: gy(scene.h_star) + 4, class: "title" }, sheet)
      .textContent = "h*";
    element("text", { x: g0 + 12, y: gy(scene.h_star) + 17 }, sheet)
      .textContent = (1000 * scene.h_star).toFixed(0);
    for (const h of [0, hMax]) {
      element("text", { x: g0 + 10, y: gy(h) + 4 }, sheet).textContent = (1000 * h).toFixed(0);
    }
    element("text", { x: g0, y: height - 4, "text-anchor": "middle", class: "title" }, sheet)
      .textContent = "h [mm]";
    element("g", { id: "gauge-markers" }, sheet);
    if (ui.state) drawMarkers();
  }

  function drawMarkers() {
    const markers = document.getElementById("markers");
    const gaugeMarkers = document.getElementById("gauge-markers");
    if (!frame || !markers || !ui.state) return;
    const { x, y, R } = frame;
    const s = ui.state;
    markers.replaceChildren();
    gaugeMarkers.replaceChildren();
    (s.inlets_hit || []).forEach((hit, j) => {
      sheet.querySelectorAll(`.inlet-${j}`).forEach((c) => {
        c.setAttribute("stroke", hit ? "#e01b1b" : "#7b3fa0");
      });
    });
    // the probe's trail, broken where it goes round the pipe
    let path = "";
    ui.trail.forEach((p, i) => {
      const jump = i === 0 || Math.abs(p[0] - ui.trail[i - 1][0]) > Math.PI * R;
      path += `${jump ? "M" : "L"}${x(p[0]).toFixed(1)},${y(p[1]).toFixed(1)}`;
    });
    if (path) element("path", { d: path, fill: "none", stroke: "#0b63ce", "stroke-width": 1,
      opacity: 0.6 }, markers);
    // the extremal points and their links (the short way round)
    const points = s.points.filter((p) => p[0] !== null && p[1] !== null);
    points.forEach((p, i) => {
      if (i > 0 && Math.abs(p[0] - points[i - 1][0]) < Math.PI * R) {
        element("line", { x1: x(points[i - 1][0]), y1: y(points[i - 1][1]), x2: x(p[0]), y2: y(p[1]),
          stroke: "#1f3b73", "stroke-width": 2 }, markers);
      }
    });
    points.forEach((p) => {
      element("circle", { cx: x(p[0]), cy: y(p[1]), r: 3.5, fill: "#1f3b73" }, markers);
    });
    if (s.probe && s.probe[0] !== null) {
      const [l, z, alpha] = s.probe;
      element("circle", { cx: x(l), cy: y(z), r: 5, fill: "#0b63ce" }, markers);
      if (alpha !== null) {
        const length = 26;
        element("line", { x1: x(l), y1: y(z), x2: x(l) + length * Math.cos(alpha),
          y2: y(z) - length * Math.sin(alpha), stroke: "#0b63ce", "stroke-width": 2.5 }, markers);
      }
    }
    // the heights on the gauge: the points (dark) and the probe (blue)
    const gauge = frame.gauge;
    const clip = (h) => gauge.y(Math.max(0, Math.min(gauge.hMax, h)));
    points.forEach((p) => {
      if (p[2] !== null) element("line", { x1: gauge.x - 8, x2: gauge.x + 8, y1: clip(p[2]),
        y2: clip(p[2]), stroke: "#1f3b73", "stroke-width": 2 }, gaugeMarkers);
    });
    const h = s.coordinates[2];
    if (h !== null && s.mode !== "conventional") {
      const py = clip(h);
      element("path", { d: `M${gauge.x - 16},${py - 5}L${gauge.x - 8},${py}L${gauge.x - 16},${py + 5}Z`,
        fill: "#0b63ce" }, gaugeMarkers);
    }
  }

})();

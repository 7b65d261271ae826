// The viewer: the state, the service's answers for it, and what is shown of both.
//
// One rule keeps it simple: every change edits `state`, then `refresh()` asks
// the service for whatever the state needs and is not known yet (the map's
// metadata, each set's CPGM, each set's path), and `render()` shows it all.

import * as api from "./api.js";
import { Controls } from "./controls.js";
import { COLOURS, LEVELS, MapView } from "./mapview.js";
import { buildTable, updateTable } from "./metrics.js";
import {
  clone, cpgmSpec, defaultSet, formatPoint, fromFragment, LAYERS, mu2Of, NAME_PATTERN, parsePoint,
  plannerSpec, pointSpec, robotSpec, SET_NAMES, toFragment,
} from "./state.js";

const $ = (id) => document.getElementById(id);

// The cursor shows the zone and P under it from the CPGM's layers, fetched
// with it when the map is small enough for them to be cheap.
const CURSOR_LAYERS_MAX_CELLS = 2_000_000;
const SETTLE_MS = 250;
const ZONES = ["safe", "caution", "danger", "fatal", "obstacle"];

let state;
let editing = 0;
// live: the named map followed (its name, the version shown, the last update's answer).
const session = { info: null, runs: [newRun(), newRun()], notes: [], live: { name: null, version: null, update: null } };

function newRun() {
  return { cpgmKey: null, cpgm: null, layers: null, layersKey: null, planKey: null, plan: null, error: null };
}

// ------------------------------------------------------------- busy
// body[data-busy] is 1 while a request or a pending refresh is outstanding:
// what the tests (and anyone scripting the page) wait on.
let busy = 1; // the page's own start, until start() has run
function setBusy(delta) {
  busy += delta;
  document.body.dataset.busy = busy > 0 ? "1" : "0";
}

function track(promise) {
  setBusy(1);
  return promise.finally(() => setBusy(-1));
}

let timer = null;
function schedule(delay = SETTLE_MS) {
  if (timer === null) setBusy(1);
  else clearTimeout(timer);
  timer = setTimeout(() => {
    timer = null;
    track(refresh()).finally(() => setBusy(-1));
  }, delay);
}

function status(text) {
  $("status").textContent = text;
}

// ------------------------------------------------------------- views
const views = [];
[0, 1].forEach((index) => views.push(new MapView($(index === 0 ? "map-a" : "map-b"), {
  click: (where) => clicked(where),
  yaw: (which, yaw, done) => {
    state[which] = { ...state[which], yaw };
    render();
    if (done) schedule(0);
  },
  cursor: (where) => showCursor(index, where),
  viewChanged: (view) => {
    // A hidden pane (no comparison) has no size: its view is nobody's to follow.
    if (views[index].canvas.offsetParent === null) return;
    views[1 - index].follow(view);
    showZoom(view);
  },
  picture: (scale, key) => {
    const [mapId, cpgmId, layer] = key.split("|");
    return track(api.layerImage(mapId, layer, cpgmId, scale));
  },
  failed: (error) => showNote(error),
  drawn: (shape) => drawn(shape),
})));

function activeSets() {
  return state.compare ? [0, 1] : [0];
}

function pictureKey(index) {
  const run = session.runs[index];
  if (state.layer === "occupancy") return `${state.map}|-|occupancy`;
  return run.cpgm ? `${state.map}|${run.cpgm.cpgm_id}|${state.layer}` : null;
}

// ------------------------------------------------------------- refresh
let generation = 0;

async function refresh() {
  const current = ++generation;
  const stale = () => current !== generation;
  writeUrl();
  if (state.name && session.live.name !== state.name) {
    // A named map: follow its latest version.
    status(`Loading the map named ${state.name}…`);
    try {
      const named = await api.namedMap(state.name);
      if (stale()) return;
      session.live = { name: named.name, version: named.version, update: null };
      if (state.map !== named.map_id) session.runs = [newRun(), newRun()];
      state.map = named.map_id;
      writeUrl();
    } catch (error) {
      if (stale()) return;
      session.live = { name: null, version: null, update: null };
      showNote(error);
      render();
      return;
    }
  }
  if (!state.map) {
    render();
    return;
  }
  if (!session.info || session.info.map_id !== state.map) {
    status("Loading the map…");
    try {
      const info = await api.mapInfo(state.map);
      if (stale()) return;
      session.info = info;
    } catch (error) {
      if (stale()) return;
      session.info = null;
      session.runs = [newRun(), newRun()];
      showNote(error);
      render();
      return;
    }
    views.forEach((view) => view.setMap(session.info));
    showMapSummary();
  }
  status("Planning…");
  await Promise.all(activeSets().map((index) => refreshSet(index, stale)));
  if (stale()) return;
  render();
  status(summary());
}

function mapBody(index) {
  return { map_id: state.map, robot: robotSpec(state.robot), cpgm: cpgmSpec(state.sets[index].cpgm) };
}

function cursorLayers() {
  const { width, height } = session.info;
  return width * height <= CURSOR_LAYERS_MAX_CELLS ? ["zone", "probability"] : [];
}

async function refreshSet(index, stale) {
  const run = session.runs[index];
  const body = mapBody(index);
  const cpgmKey = JSON.stringify(body);
  if (run.cpgmKey !== cpgmKey) {
    const layers = cursorLayers();
    try {
      const answer = await api.buildCpgm({ ...body, layers });
      if (stale()) return;
      Object.assign(run, newRun(), { cpgmKey, cpgm: answer, layers: decodeLayers(answer.layers), layersKey: cpgmKey });
    } catch (error) {
      if (stale()) return;
      Object.assign(run, newRun(), { cpgmKey, error });
      return;
    }
  } else if (run.cpgm && run.layersKey !== cpgmKey && cursorLayers().length) {
    // An upload built the CPGM without its layers (the map's size was not known yet).
    try {
      const answer = await api.buildCpgm({ ...body, layers: cursorLayers() });
      if (stale()) return;
      Object.assign(run, { layers: decodeLayers(answer.layers), layersKey: cpgmKey });
    } catch (error) {
      if (stale()) return;
      run.layersKey = cpgmKey;
      showNote(error);
    }
  }
  if (!run.cpgm) return;
  if (!state.start || !state.goal) {
    Object.assign(run, { plan: null, planKey: null, error: null });
    return;
  }
  const planBody = {
    ...body,
    planner: plannerSpec(state.sets[index].planner),
    start: pointSpec(state.start),
    goal: pointSpec(state.goal),
    via: state.via.map(pointSpec),
  };
  const planKey = JSON.stringify(planBody);
  if (run.planKey === planKey) return;
  try {
    const answer = await api.plan(planBody);
    if (stale()) return;
    Object.assign(run, { plan: answer, planKey, error: null });
  } catch (error) {
    if (stale()) return;
    Object.assign(run, { plan: null, planKey, error });
  }
}

function decodeLayers(layers) {
  const decoded = {};
  for (const [name, layer] of Object.entries(layers || {})) {
    const bytes = Uint8Array.from(atob(layer.data), (c) => c.charCodeAt(0));
    // Little-endian on the wire, as every browser's machine is.
    decoded[name] = layer.dtype === "uint8" ? bytes : new Float32Array(bytes.buffer);
  }
  return decoded;
}

/** Ask again, even for what is known (the Plan button, a new key): a failure may have passed. */
function refreshAgain() {
  for (const run of session.runs) {
    if (!run.cpgm) run.cpgmKey = null;
    run.planKey = null;
  }
  schedule(0);
}

// ------------------------------------------------------------- points
function clicked({ cell, shift }) {
  const point = { cell, yaw: null };
  if (shift && state.start) {
    state.via = [...state.via, point];
  } else if (!state.start || state.goal) {
    // A click after a complete plan starts a new one.
    Object.assign(state, { start: point, goal: null, via: [] });
  } else {
    state.goal = point;
  }
  session.runs.forEach((run) => { run.error = run.cpgm ? null : run.error; });
  render();
  schedule(0);
}

function readPoints() {
  try {
    const start = parsePoint($("start-text").value);
    const goal = parsePoint($("goal-text").value);
    const via = $("via-text").value.split(";").map(parsePoint).filter(Boolean);
    Object.assign(state, { start, goal, via });
    return true;
  } catch (error) {
    showNote(error);
    return false;
  }
}

function nearestFix(index) {
  const error = session.runs[index].error;
  const nearest = error && error.details && error.details.nearest_passable;
  if (!nearest) return;
  const which = error.code === "START_BLOCKED" ? "start" : "goal";
  state[which] = { cell: nearest.cell, yaw: state[which] ? state[which].yaw : null };
  schedule(0);
}

// ------------------------------------------------------------- maps
async function uploadFiles(fileList) {
  const files = {};
  for (const file of fileList) {
    const extension = file.name.toLowerCase().split(".").pop();
    if (extension === "yaml" || extension === "yml") files.yaml = file;
    else if (extension === "pgm" || extension === "png") files.image = file;
    else if (extension === "map") files.movingai = file;
  }
  const request = { robot: robotSpec(state.robot), cpgm: cpgmSpec(state.sets[0].cpgm) };
  const name = $("map-name").value.trim();
  if (name) request.name = name; // an upload under a name: its next version
  let parts;
  if (files.movingai) {
    request.map = { resolution: Number($("movingai-resolution").value) };
    parts = { movingai: files.movingai };
  } else if (files.yaml && files.image) {
    parts = { yaml: files.yaml, image: files.image };
  } else {
    showNote(new Error("Choose a map_server YAML and its image together (or one MovingAI .map)."));
    return;
  }
  status(`Uploading ${Object.values(parts).map((f) => f.name).join(" and ")}…`);
  let answer;
  try {
    answer = await track(api.uploadMap(request, parts));
  } catch (error) {
    showNote(error);
    status("The upload failed.");
    return;
  }
  const run = newRun();
  // The upload built set A's CPGM: its answer is that set's, build time included.
  run.cpgmKey = JSON.stringify({ map_id: answer.map_id, robot: request.robot, cpgm: request.cpgm });
  run.cpgm = answer;
  session.runs = [run, newRun()];
  session.info = null;
  Object.assign(state, { map: answer.map_id, name: answer.name || null, start: null, goal: null, via: [] });
  session.live = { name: answer.name || null, version: answer.version || null, update: null };
  session.notes = [];
  schedule(0);
  listMaps();
}

async function listMaps() {
  let listing;
  try {
    listing = await track(api.listMaps());
  } catch (error) {
    showNote(error);
    return;
  }
  const select = $("cached-maps");
  select.replaceChildren(new Option("(choose a map)", ""));
  for (const map of listing.maps) {
    const text = `${map.map_id.slice(0, 10)}… · ${map.width} × ${map.height} · ${map.resolution} m · ${map.cpgms.length} CPGM${map.cpgms.length === 1 ? "" : "s"}`;
    const option = new Option(text, map.map_id, false, map.map_id === state.map);
    option.title = map.cpgms.map((c) => `${c.cpgm_id} (Ri ${c.inscribed_radius} m, Rw ${c.circumscribed_radius} m, ${c.mode})`).join("\n");
    select.append(option);
  }
  session.listing = listing;
  showMapSummary();
}

function showMapSummary() {
  const info = session.info;
  if (!info) {
    $("map-summary").textContent = state.map ? `Map ${state.map.slice(0, 12)}…` : "No map loaded.";
    return;
  }
  const { origin } = info;
  const listed = session.listing && session.listing.maps.find((m) => m.map_id === info.map_id);
  const cpgms = listed ? listed.cpgms.map((c) => `${c.cpgm_id.slice(0, 10)}… (Ri ${c.inscribed_radius}, Rw ${c.circumscribed_radius}, ${c.mode})`) : [];
  $("map-summary").textContent = `${info.width} × ${info.height} cells of ${info.resolution} m, origin (${origin.x}, ${origin.y}, ${origin.yaw}); `
    + `${info.cell_counts.occupied} occupied, ${info.cell_counts.unknown} unknown. Map ${info.map_id}.`
    + (cpgms.length ? ` CPGMs: ${cpgms.join("; ")}.` : "");
}

// ------------------------------------------------------------- live maps
/** Keep the map shown under the typed name (`POST /maps` with its map_id and a name). */
async function nameMap() {
  const name = $("map-name").value.trim();
  if (!NAME_PATTERN.test(name)) {
    showNote(new Error("A name is 1 to 64 letters, digits, '.', '_' or '-'."));
    return;
  }
  if (!state.map) {
    showNote(new Error("Load a map first, then name it."));
    return;
  }
  try {
    const answer = await track(api.buildCpgm({ ...mapBody(0), name }));
    session.live = { name: answer.name, version: answer.version, update: null };
    Object.assign(state, { name: answer.name, map: answer.map_id });
    session.notes = [];
  } catch (error) {
    showNote(error);
  }
  render();
  listMaps();
}

/** A rectangle or polygon drawn on the map: one update of the named map, then replan. */
async function drawn(shape) {
  if (!state.name || !session.live.name) {
    showNote(new Error("Keep the map under a name first (Live map), then draw on it."));
    return;
  }
  const view = views[0];
  const polygon = shape.points.map(({ col, row }) => {
    const { x, y } = view.worldAt(col, row);
    return [x, y];
  });
  const value = document.querySelector('input[name="edit-value"]:checked').value;
  status(`Updating ${state.name}…`);
  try {
    const answer = await track(api.updateMap(state.name, {
      patches: [{ polygon, value }], base_version: session.live.version,
    }));
    session.live = { name: answer.name, version: answer.version, update: answer };
    state.map = answer.map_id;
    session.notes = [];
  } catch (error) {
    // Another client updated it first (VERSION_CONFLICT): show its latest version.
    if (error.code === "VERSION_CONFLICT") session.live = { name: null, version: null, update: null };
    showNote(error);
  }
  schedule(0);
}

function showLive() {
  const { name, version, update } = session.live;
  if (!name) {
    $("live-summary").textContent = "Not a named map.";
    return;
  }
  let text = `${name}, version ${version}.`;
  if (update) {
    const cpgms = update.cpgms.length;
    text += ` Last update: ${update.changed_cells} cells changed in ${update.update_ms.toFixed(2)} ms`
      + ` (${cpgms} CPGM${cpgms === 1 ? "" : "s"} updated in place).`;
  }
  $("live-summary").textContent = text;
  if (document.activeElement !== $("map-name")) $("map-name").value = name;
}

// ------------------------------------------------------------- render
function render() {
  writeUrl();
  const active = activeSets();
  document.querySelector('.pane[data-set="1"]').hidden = !state.compare;
  $("edit-set").disabled = !state.compare;
  $("copy-a-to-b").disabled = !state.compare;
  $("b-traditional").disabled = !state.compare;
  document.querySelectorAll(".set-name").forEach((el) => { el.textContent = state.compare ? `(set ${SET_NAMES[editing]})` : ""; });
  active.forEach((index) => {
    const run = session.runs[index];
    const nearest = run.error && run.error.details && run.error.details.nearest_passable;
    views[index].setPicture(state.map ? pictureKey(index) : null);
    views[index].setOverlay({
      start: state.start,
      goal: state.goal,
      via: state.via,
      cells: run.plan ? run.plan.path.cells : null,
      smoothed: run.plan && run.plan.path.smoothed ? run.plan.path.smoothed.poses : null,
      nearest: nearest ? nearest.cell : null,
    });
    $(index === 0 ? "title-a" : "title-b").textContent = paneTitle(index);
  });
  updateTable($("metrics"), [0, 1].map((i) => (active.includes(i) ? session.runs[i] : null)));
  showErrors();
  showPointFields();
  showLegend();
  showLive();
}

function paneTitle(index) {
  const { cpgm, planner } = state.sets[index];
  const zones = cpgm.preset === "custom" ? `factors ${cpgm.danger_factor}/${cpgm.safe_factor}` : `collision state ${cpgm.preset}`;
  const name = state.compare ? `${SET_NAMES[index]}: ` : "";
  return `${name}mu1 ${planner.mu1.toFixed(2)} · mu2 ${mu2Of(planner.mu1).toFixed(2)} · ${cpgm.mode} · ${zones} · ${planner.heuristic}`;
}

function summary() {
  const parts = activeSets().map((index) => {
    const run = session.runs[index];
    const name = state.compare ? `${SET_NAMES[index]}: ` : "";
    if (run.error) return `${name}${run.error.code}`;
    if (run.plan) return `${name}${run.plan.metrics.length_m.toFixed(3)} m in ${run.plan.metrics.search_ms.toFixed(2)} ms`;
    return `${name}${state.start ? "click the goal" : "click the start"}`;
  });
  return parts.join(" · ");
}

function showErrors() {
  const box = $("errors");
  box.replaceChildren();
  activeSets().forEach((index) => {
    const error = session.runs[index].error;
    if (!error) return;
    const p = document.createElement("p");
    p.dataset.set = String(index);
    p.dataset.code = error.code;
    const prefix = state.compare ? `${SET_NAMES[index]}: ` : "";
    const lines = [`${prefix}${error.text || error.message}`];
    for (const item of (error.details && error.details.errors) || []) {
      lines.push(`  ${item.loc.join(".")}: ${item.msg}`);
    }
    p.textContent = lines.join("\n");
    box.append(p);
    if (error.details && error.details.nearest_passable) {
      const button = document.createElement("button");
      button.type = "button";
      const which = error.code === "START_BLOCKED" ? "start" : "goal";
      button.textContent = `Move the ${which} to the nearest passable cell`;
      button.addEventListener("click", () => nearestFix(index));
      box.append(button);
    }
    if (error.code === "UNAUTHORIZED") $("api-key").focus();
  });
  for (const note of session.notes) {
    const p = document.createElement("p");
    p.dataset.code = note.code || "PAGE";
    p.textContent = note.text || note.message;
    box.append(p);
  }
}

/** An error that is not one set's: an upload, the map listing, a field that does not read. */
function showNote(error) {
  session.notes = [error];
  showErrors();
  if (error.code === "UNAUTHORIZED") $("api-key").focus();
}

function showPointFields() {
  const fields = [["start-text", formatPoint(state.start)], ["goal-text", formatPoint(state.goal)],
    ["via-text", state.via.map(formatPoint).join("; ")]];
  for (const [id, text] of fields) {
    if (document.activeElement !== $(id)) $(id).value = text;
  }
}

function showCursor(index, where) {
  const el = $("cursor");
  if (!where) {
    el.textContent = "Move the pointer over the map for its coordinates.";
    return;
  }
  const parts = [`x ${where.x.toFixed(3)} m`, `y ${where.y.toFixed(3)} m`];
  if (where.inside) {
    parts.push(`cell [${where.cell[0]}, ${where.cell[1]}]`);
    const layers = session.runs[index].layers;
    if (layers && session.info) {
      const at = where.cell[0] * session.info.width + where.cell[1];
      if (layers.zone) parts.push(`zone ${ZONES[layers.zone[at]]}`);
      if (layers.probability) parts.push(`P ${layers.probability[at].toFixed(3)}`);
    }
  } else {
    parts.push("outside the map");
  }
  el.textContent = parts.join(" · ");
}

function showZoom(view) {
  const z = view.z;
  $("zoom-level").textContent = `${Number(z.toFixed(3))} px per cell`;
  $("zoom-in").disabled = z === LEVELS[LEVELS.length - 1];
  $("zoom-out").disabled = z === LEVELS[0];
}

const LEGENDS = {
  zone: [["safe", "sw-safe"], ["caution", "sw-caution"], ["danger", "sw-danger"], ["fatal", "sw-fatal"], ["obstacle", "sw-obstacle"], ["unknown", "sw-unknown"]],
  probability: [["P 0 → 1", "sw-viridis"], ["obstacle", "sw-obstacle"], ["unknown", "sw-unknown"]],
  distance: [["distance 0 → largest", "sw-viridis"], ["obstacle", "sw-obstacle"], ["unknown", "sw-unknown"]],
  occupancy: [["free", "sw-free"], ["occupied", "sw-obstacle"], ["unknown", "sw-unknown"]],
};
const OVERLAY_LEGEND = [["grid path", "sw-path"], ["smoothed path", "sw-smoothed"], ["start", "sw-start"], ["goal", "sw-goal"], ["nearest passable", "sw-nearest"]];

function showLegend() {
  const list = $("legend");
  list.replaceChildren();
  for (const [text, swatch] of [...LEGENDS[state.layer], ...OVERLAY_LEGEND]) {
    const item = document.createElement("li");
    const box = document.createElement("span");
    box.className = `swatch ${swatch}`;
    box.setAttribute("aria-hidden", "true");
    item.append(box, text);
    list.append(item);
  }
}

// ------------------------------------------------------------- URL
function writeUrl() {
  const fragment = toFragment(state);
  if (location.hash.replace(/^#/, "") !== fragment) {
    history.replaceState(null, "", `${location.pathname}${location.search}${fragment ? `#${fragment}` : ""}`);
  }
}

function loadUrl() {
  const { state: read, ignored } = fromFragment(location.hash);
  state = read;
  session.notes = ignored.length ? [new Error(`Ignored in the URL: ${ignored.join("; ")}`)] : [];
  $(`layer-${state.layer}`).checked = true;
  $("compare-on").checked = state.compare;
}

// ------------------------------------------------------------- wiring
function wire() {
  const controls = new Controls({
    state: () => state,
    editing: () => editing,
    changed: () => {
      session.notes = [];
      schedule();
    },
    invalid: (message) => showNote(new Error(message)),
  });
  const showSettings = () => controls.show();

  const key = $("api-key");
  key.value = api.apiKey();
  const saveKey = () => {
    if (key.value.trim() === api.apiKey()) return;
    api.setApiKey(key.value.trim());
    session.notes = [];
    listMaps();
    refreshAgain();
  };
  key.addEventListener("change", saveKey);
  $("key-form").addEventListener("submit", (event) => {
    event.preventDefault();
    saveKey();
  });
  $("api-key-forget").addEventListener("click", () => {
    api.setApiKey("");
    key.value = "";
  });

  $("map-files").addEventListener("change", (event) => {
    const input = event.target;
    const chosen = [...input.files];
    // Cleared, so that choosing the same files again uploads them again.
    input.value = "";
    if (chosen.length) uploadFiles(chosen);
  });
  $("refresh-maps").addEventListener("click", () => listMaps());
  $("cached-maps").addEventListener("change", (event) => {
    if (!event.target.value) return;
    Object.assign(state, { map: event.target.value, name: null, start: null, goal: null, via: [] });
    session.live = { name: null, version: null, update: null };
    session.runs = [newRun(), newRun()];
    session.notes = [];
    schedule(0);
  });

  $("name-map").addEventListener("click", () => nameMap());
  $("map-name").addEventListener("keydown", (event) => {
    if (event.key === "Enter") {
      event.preventDefault();
      nameMap();
    }
  });
  document.querySelectorAll('input[name="edit-tool"]').forEach((radio) => {
    radio.addEventListener("change", () => views.forEach((view) => view.setTool(radio.value)));
  });

  $("compare-on").addEventListener("change", (event) => {
    state.compare = event.target.checked;
    if (!state.compare) {
      editing = 0;
      $("edit-a").checked = true;
      showSettings();
    }
    render();
    if (state.compare) views[1].follow(views[0].view);
    schedule(0);
  });
  document.querySelectorAll('input[name="edit-set"]').forEach((radio) => {
    radio.addEventListener("change", () => {
      editing = Number(radio.value);
      showSettings();
      render();
    });
  });
  $("copy-a-to-b").addEventListener("click", () => {
    state.sets[1] = clone(state.sets[0]);
    showSettings();
    schedule(0);
  });
  $("b-traditional").addEventListener("click", () => {
    state.sets[1] = { cpgm: clone(state.sets[0].cpgm), planner: { ...clone(state.sets[0].planner), mu1: defaultSet(1).planner.mu1 } };
    showSettings();
    schedule(0);
  });

  document.querySelectorAll('input[name="layer"]').forEach((radio) => {
    radio.addEventListener("change", () => {
      state.layer = radio.value;
      render();
    });
  });
  $("zoom-in").addEventListener("click", () => views[0].zoom(1));
  $("zoom-out").addEventListener("click", () => views[0].zoom(-1));
  $("zoom-fit").addEventListener("click", () => views[0].fit());

  $("settings").addEventListener("submit", (event) => {
    event.preventDefault();
    if (readPoints()) refreshAgain();
  });
  for (const id of ["start-text", "goal-text", "via-text"]) {
    $(id).addEventListener("change", () => {
      if (readPoints()) schedule(0);
    });
  }
  $("clear-points").addEventListener("click", () => {
    Object.assign(state, { start: null, goal: null, via: [] });
    schedule(0);
  });

  window.addEventListener("hashchange", () => {
    loadUrl();
    session.live = { name: null, version: null, update: null };
    editing = 0;
    $("edit-a").checked = true;
    showSettings();
    schedule(0);
  });

  showSettings();
}

function start() {
  loadUrl();
  buildTable($("metrics"));
  wire();
  render();
  status(state.map ? "Loading…" : "Upload a map, or choose one the service has cached.");
  listMaps();
  schedule(0);
  setBusy(-1);
}

start();

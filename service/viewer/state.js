// What the page shows, as plain data; its URL form (so a view can be shared);
// and the request bodies the API takes for it.
//
// The state lives in the URL's fragment (#...), which the browser never sends
// to the server. Only values that differ from the defaults are written, with
// the API's own field names, so a shared link stays short and readable:
//   #map=<id>&robot=r0.3&compare=1&b.mu1=1&start=c12,40&goal=x3.5,2.25@1.57
// A named map is written by its name (#name=floor-1): the link shows its latest version.

export const LAYERS = ["zone", "probability", "distance", "occupancy"];
const HEURISTICS = ["model", "landmarks", "octile", "euclidean"];
const MODES = ["exponential", "zoned"];
const FATAL_RADII = ["circumscribed", "inscribed"];
const PRESETS = ["custom", "1", "2", "3"];
export const SET_NAMES = ["A", "B"];

/** The parameters of one set: the CPGM's and the planner's. */
export function defaultSet(index) {
  return {
    cpgm: {
      preset: "custom",
      mode: "exponential",
      danger_factor: 1.5,
      safe_factor: 2.0,
      fatal_radius: "circumscribed",
      decay: null,
      zone_values: [0.8, 0.5, 0.3],
    },
    planner: {
      // Set B starts as the paper's traditional A* (pure length), so that
      // turning the comparison on shows its Table 1 at once.
      mu1: index === 0 ? 0.3 : 1.0,
      heuristic: "model",
      diagonal: true,
      corner_cutting: false,
      goal_tolerance_m: 0.0,
      smooth: true,
    },
  };
}

export const NAME_PATTERN = /^[A-Za-z0-9._-]{1,64}$/;

export function defaultState() {
  return {
    map: null,
    name: null, // a named map: the page follows its latest version
    layer: "zone",
    robot: {
      kind: "radius",
      radius: 0.3,
      inscribed: 0.25,
      circumscribed: 0.35,
      footprint: [[0.35, 0.25], [0.35, -0.25], [-0.35, -0.25], [-0.35, 0.25]],
    },
    compare: false,
    sets: [defaultSet(0), defaultSet(1)],
    start: null,
    goal: null,
    via: [],
  };
}

export function clone(value) {
  return structuredClone(value);
}

// ------------------------------------------------------------------ requests
export function robotSpec(robot) {
  if (robot.kind === "radii") {
    return { inscribed_radius: robot.inscribed, circumscribed_radius: robot.circumscribed };
  }
  if (robot.kind === "footprint") return { footprint: robot.footprint };
  return { radius: robot.radius };
}

export function cpgmSpec(cpgm) {
  const spec = { mode: cpgm.mode };
  if (cpgm.preset === "custom") {
    spec.danger_factor = cpgm.danger_factor;
    spec.safe_factor = cpgm.safe_factor;
    spec.fatal_radius = cpgm.fatal_radius;
  } else {
    // The service refuses a state together with the factors it sets.
    spec.collision_state = Number(cpgm.preset);
  }
  if (cpgm.decay !== null) spec.decay = cpgm.decay;
  if (cpgm.mode === "zoned") spec.zone_values = cpgm.zone_values;
  return spec;
}

/** mu2 is 1 - mu1, rounded so that the two add up to 1 as the service checks it. */
export function mu2Of(mu1) {
  return Number((1 - mu1).toFixed(6));
}

export function plannerSpec(planner) {
  return {
    mu1: planner.mu1,
    mu2: mu2Of(planner.mu1),
    heuristic: planner.heuristic,
    diagonal: planner.diagonal,
    corner_cutting: planner.corner_cutting,
    goal_tolerance_m: planner.goal_tolerance_m,
    smooth: planner.smooth,
  };
}

/** A point on the wire: `{cell: [r, c]}` (clicked) or `{x, y}` (typed), with its yaw. */
export function pointSpec(point) {
  const spec = point.cell ? { cell: point.cell } : { x: point.x, y: point.y };
  if (point.yaw !== null && point.yaw !== undefined) spec.yaw = point.yaw;
  return spec;
}

// --------------------------------------------------------------- point text
const NUMBER = String.raw`[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?`;
const CELL_TEXT = new RegExp(String.raw`^\[\s*(\d+)\s*,\s*(\d+)\s*\](?:\s*,\s*(${NUMBER}))?$`);
const WORLD_TEXT = new RegExp(String.raw`^(${NUMBER})\s*,\s*(${NUMBER})(?:\s*,\s*(${NUMBER}))?$`);

/** `"x, y[, yaw]"` (metres, radians) or `"[row, col][, yaw]"`; null when empty; throws when wrong. */
export function parsePoint(text) {
  const trimmed = text.trim();
  if (!trimmed) return null;
  let match = CELL_TEXT.exec(trimmed);
  if (match) {
    return { cell: [Number(match[1]), Number(match[2])], yaw: match[3] === undefined ? null : Number(match[3]) };
  }
  match = WORLD_TEXT.exec(trimmed);
  if (match) {
    return { x: Number(match[1]), y: Number(match[2]), yaw: match[3] === undefined ? null : Number(match[3]) };
  }
  throw new Error(`"${trimmed}" is not "x, y" in metres nor "[row, col]", each with an optional yaw`);
}

export function formatPoint(point) {
  if (!point) return "";
  const where = point.cell ? `[${point.cell[0]}, ${point.cell[1]}]` : `${round(point.x)}, ${round(point.y)}`;
  return point.yaw === null || point.yaw === undefined ? where : `${where}, ${round(point.yaw)}`;
}

function round(value, digits = 4) {
  return String(Number(value.toFixed(digits)));
}

// ----------------------------------------------------------------- URL form
function pointToUrl(point) {
  const where = point.cell ? `c${point.cell[0]},${point.cell[1]}` : `x${point.x},${point.y}`;
  return point.yaw === null || point.yaw === undefined ? where : `${where}@${point.yaw}`;
}

function pointFromUrl(text) {
  const match = /^([cx])([^,@]+),([^,@]+)(?:@(.+))?$/.exec(text);
  if (!match) throw new Error(`bad point ${text}`);
  const a = finite(match[2]);
  const b = finite(match[3]);
  const yaw = match[4] === undefined ? null : finite(match[4]);
  if (match[1] === "c") {
    if (!Number.isInteger(a) || !Number.isInteger(b) || a < 0 || b < 0) throw new Error(`bad cell ${text}`);
    return { cell: [a, b], yaw };
  }
  return { x: a, y: b, yaw };
}

function finite(text) {
  const value = Number(text);
  if (text.trim() === "" || !Number.isFinite(value)) throw new Error(`not a number: ${text}`);
  return value;
}

function robotToUrl(robot) {
  if (robot.kind === "radii") return `i${robot.inscribed},${robot.circumscribed}`;
  if (robot.kind === "footprint") return `f${robot.footprint.map((v) => v.join(",")).join(";")}`;
  return `r${robot.radius}`;
}

function robotFromUrl(text, robot) {
  const kind = text[0];
  const rest = text.slice(1);
  if (kind === "r") return { ...robot, kind: "radius", radius: finite(rest) };
  if (kind === "i") {
    const [inscribed, circumscribed] = rest.split(",").map(finite);
    if (circumscribed === undefined) throw new Error("two radii expected");
    return { ...robot, kind: "radii", inscribed, circumscribed };
  }
  if (kind === "f") {
    const footprint = rest.split(";").map((v) => {
      const xy = v.split(",").map(finite);
      if (xy.length !== 2) throw new Error("x,y expected");
      return xy;
    });
    return { ...robot, kind: "footprint", footprint };
  }
  throw new Error(`bad robot ${text}`);
}

// Each field of a set: how it reads from and writes to the URL.
const SET_FIELDS = {
  "cpgm.preset": [(v) => oneOf(v, PRESETS), String],
  "cpgm.mode": [(v) => oneOf(v, MODES), String],
  "cpgm.danger_factor": [finite, String],
  "cpgm.safe_factor": [finite, String],
  "cpgm.fatal_radius": [(v) => oneOf(v, FATAL_RADII), String],
  "cpgm.decay": [(v) => (v === "" ? null : finite(v)), (v) => (v === null ? "" : String(v))],
  "cpgm.zone_values": [(v) => threeNumbers(v), (v) => v.join(",")],
  "planner.mu1": [finite, String],
  "planner.heuristic": [(v) => oneOf(v, HEURISTICS), String],
  "planner.diagonal": [flag, (v) => (v ? "1" : "0")],
  "planner.corner_cutting": [flag, (v) => (v ? "1" : "0")],
  "planner.goal_tolerance_m": [finite, String],
  "planner.smooth": [flag, (v) => (v ? "1" : "0")],
};

function oneOf(value, allowed) {
  if (!allowed.includes(value)) throw new Error(`${value} is not one of ${allowed.join(", ")}`);
  return value;
}

function flag(value) {
  return oneOf(value, ["0", "1"]) === "1";
}

function threeNumbers(value) {
  const numbers = value.split(",").map(finite);
  if (numbers.length !== 3) throw new Error("three numbers expected");
  return numbers;
}

function fieldKey(path) {
  return path.split(".")[1];
}

/** The fragment (without `#`) that describes `state`. */
export function toFragment(state) {
  const params = new URLSearchParams();
  const defaults = defaultState();
  if (state.name) params.set("name", state.name);
  else if (state.map) params.set("map", state.map);
  if (state.layer !== defaults.layer) params.set("layer", state.layer);
  if (robotToUrl(state.robot) !== robotToUrl(defaults.robot)) params.set("robot", robotToUrl(state.robot));
  if (state.compare) params.set("compare", "1");
  state.sets.forEach((set, index) => {
    const fallback = defaultSet(index);
    for (const [path, [, write]] of Object.entries(SET_FIELDS)) {
      const [group] = path.split(".");
      const value = write(set[group][fieldKey(path)]);
      if (value !== write(fallback[group][fieldKey(path)])) {
        params.set(`${SET_NAMES[index].toLowerCase()}.${fieldKey(path)}`, value);
      }
    }
  });
  if (state.start) params.set("start", pointToUrl(state.start));
  if (state.goal) params.set("goal", pointToUrl(state.goal));
  if (state.via.length) params.set("via", state.via.map(pointToUrl).join(";"));
  // URLSearchParams writes "," and ";" escaped; they are safe in a fragment and easier to read.
  return params.toString().replaceAll("%2C", ",").replaceAll("%3B", ";").replaceAll("%40", "@");
}

/** The state a fragment describes, and what in it was ignored (with why). */
export function fromFragment(fragment) {
  const state = defaultState();
  const ignored = [];
  const params = new URLSearchParams(fragment.replace(/^#/, ""));
  const read = (name, apply) => {
    if (!params.has(name)) return;
    try {
      apply(params.get(name));
    } catch (exc) {
      ignored.push(`${name}: ${exc.message}`);
    }
  };
  read("map", (v) => {
    if (!/^[0-9a-f]{64}$/.test(v)) throw new Error("not a map id");
    state.map = v;
  });
  read("name", (v) => {
    if (!NAME_PATTERN.test(v)) throw new Error("not a map name");
    state.name = v;
  });
  read("layer", (v) => { state.layer = oneOf(v, LAYERS); });
  read("robot", (v) => { state.robot = robotFromUrl(v, state.robot); });
  read("compare", (v) => { state.compare = flag(v); });
  state.sets.forEach((set, index) => {
    for (const [path, [parse]] of Object.entries(SET_FIELDS)) {
      const [group] = path.split(".");
      read(`${SET_NAMES[index].toLowerCase()}.${fieldKey(path)}`, (v) => {
        set[group][fieldKey(path)] = parse(v);
      });
    }
  });
  read("start", (v) => { state.start = pointFromUrl(v); });
  read("goal", (v) => { state.goal = pointFromUrl(v); });
  read("via", (v) => { state.via = v.split(";").filter(Boolean).map(pointFromUrl); });
  return { state, ignored };
}

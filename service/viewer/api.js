// The service's public HTTP API, exactly as every other client has it.
//
// URLs are relative to the page (served at <base>/viewer), so the page keeps
// working behind a proxy that adds a path prefix. The API key lives in this
// tab's sessionStorage only: it never enters the URL, a cookie or localStorage.

const KEY_STORAGE = "cpgm.apiKey";

export class ApiError extends Error {
  constructor(status, code, message, details) {
    super(message);
    this.status = status;
    this.code = code;
    this.details = details || {};
  }

  /** The error as the service words it: its code and its message. */
  get text() {
    return `${this.code}: ${this.message}`;
  }
}

export function apiKey() {
  return sessionStorage.getItem(KEY_STORAGE) || "";
}

export function setApiKey(value) {
  if (value) {
    sessionStorage.setItem(KEY_STORAGE, value);
  } else {
    sessionStorage.removeItem(KEY_STORAGE);
  }
}

function address(path, query) {
  const url = new URL(path, document.baseURI);
  for (const [name, value] of Object.entries(query || {})) {
    if (value !== undefined && value !== null) url.searchParams.set(name, String(value));
  }
  return url;
}

async function send(method, path, { json, form, query } = {}) {
  const headers = {};
  const key = apiKey();
  if (key) headers["X-API-Key"] = key;
  let body;
  if (json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(json);
  } else if (form !== undefined) {
    body = form; // the browser writes the multipart boundary itself
  }
  let response;
  try {
    response = await fetch(address(path, query), {
      method, headers, body, credentials: "omit", cache: "no-store",
    });
  } catch (exc) {
    throw new ApiError(0, "UNREACHABLE", `the service did not answer (${exc.message})`);
  }
  if (!response.ok) throw await errorOf(response);
  return response;
}

async function errorOf(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // Not the service's error body (a proxy's page, say): worded from the status below.
  }
  const error = body && body.error;
  if (error && typeof error.code === "string") {
    return new ApiError(response.status, error.code, error.message, error.details);
  }
  return new ApiError(response.status, `HTTP_${response.status}`, response.statusText || "no error body");
}

/** `GET /maps`: the cached maps, with their size, resolution and CPGMs. */
export async function listMaps() {
  return (await send("GET", "maps")).json();
}

/** `GET /maps/{map_id}`: origin, resolution, size, cell counts. */
export async function mapInfo(mapId) {
  return (await send("GET", `maps/${encodeURIComponent(mapId)}`)).json();
}

/** `POST /maps` with a JSON body (a cached map by its `map_id`). */
export async function buildCpgm(body) {
  return (await send("POST", "maps", { json: body })).json();
}

/**
 * `POST /maps` as multipart/form-data: the request JSON and the map's files,
 * `{yaml, image}` (map_server) or `{movingai}`.
 */
export async function uploadMap(request, files) {
  const form = new FormData();
  form.append("request", new Blob([JSON.stringify(request)], { type: "application/json" }));
  for (const [part, file] of Object.entries(files)) form.append(part, file, file.name);
  return (await send("POST", "maps", { form })).json();
}

/** `GET /maps/{name}`: a named map's latest version (its map_id, version, size...). */
export async function namedMap(name) {
  return (await send("GET", `maps/${encodeURIComponent(name)}`)).json();
}

/** `POST /maps/{name}/updates`: patches to a named map, the next version. */
export async function updateMap(name, body) {
  return (await send("POST", `maps/${encodeURIComponent(name)}/updates`, { json: body })).json();
}

/** `POST /plan`. */
export async function plan(body) {
  return (await send("POST", "plan", { json: body })).json();
}

/**
 * `GET /maps/{map_id}/image.png` without legend: exactly ceil(H * scale) x
 * ceil(W * scale) pixels, y up, ready to draw at cell positions.
 */
export async function layerImage(mapId, layer, cpgmId, scale) {
  const query = { layer, scale, legend: "false" };
  if (layer !== "occupancy") query.cpgm_id = cpgmId;
  const response = await send("GET", `maps/${encodeURIComponent(mapId)}/image.png`, { query });
  return createImageBitmap(await response.blob());
}

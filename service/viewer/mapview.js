// A map on a canvas: the service's layer picture, pan and zoom, the path overlay.
//
// Zoom levels above one pixel per cell are whole (n): the service's picture of
// scale 1 is drawn n times larger with smoothing off, every cell an n x n
// square. Below, the service draws the picture of scale 1/k itself, each pixel
// the worst cell of its k x k block, with k the smallest that lets the browser
// magnify it (by 1 to 2) rather than shrink it. Shrinking would drop rows and
// columns, and thin walls with them; this way a wall one cell thick stays
// visible at every zoom.
//
// Screen positions are in device pixels. The view is the zoom z and the device
// position (bx, by), whole, of the map's outer bottom-left corner, so cell
// [r, c] covers x in [bx + c z, bx + (c + 1) z) and y in [by - (r + 1) z, by - r z).
// The canvas publishes it as data-view, for whoever scripts the page.

export const LEVELS = [
  1 / 32, 1 / 24, 1 / 16, 1 / 12, 1 / 8, 1 / 6, 1 / 4, 1 / 3, 1 / 2, 2 / 3, 3 / 4,
  1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64,
];

export const COLOURS = {
  path: "rgb(255, 140, 0)",
  smoothed: "rgb(0, 200, 255)",
  start: "rgb(220, 0, 0)",
  goal: "rgb(0, 60, 220)",
  via: "rgb(255, 255, 255)",
  nearest: "rgb(0, 170, 0)",
  sketch: "rgb(200, 0, 200)",
  outline: "rgb(90, 90, 90)",
  background: "rgb(213, 216, 221)",
};

const CLICK_SLOP_PX = 4;
const MARKER_HIT_PX = 12;
const CACHED_PICTURES = 8;

export class MapView {
  /**
   * `handlers`: `click({cell, shift})`, `yaw(which, yaw, done)`, `cursor(where | null)`,
   * `viewChanged(view)`, `picture(scale, key) -> Promise<ImageBitmap>` for the layer shown,
   * `failed(error)` when it could not be had, `drawn(shape)` when a rectangle or polygon
   * has been drawn with a drawing tool (`{kind, points: [{col, row}, ...]}`, grid units).
   */
  constructor(canvas, handlers) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.handlers = handlers;
    this.map = null;
    this.view = null;
    this.pictureKey = null;
    this.pictures = new Map(); // `${key}|${scale}` -> {bitmap, scale}; insertion order = age
    this.loading = new Set();
    this.failed = new Set(); // pictures the service refused: not asked for again until the layer changes
    this.overlay = {};
    this.pointer = null;
    this.tool = "none"; // "rectangle" or "polygon": drawing instead of placing points
    this.sketch = null; // the shape being drawn: {kind, points, cursor}
    this.dpr = window.devicePixelRatio || 1;
    this.bindEvents();
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    this.resize();
  }

  // ------------------------------------------------------------- setup
  /** `info`: the answer of `GET /maps/{id}` (width, height, resolution, origin). */
  setMap(info) {
    const same = this.map && this.map.map_id === info.map_id;
    this.map = info;
    if (!same) {
      this.forgetPictures();
      this.view = null;
      this.fit();
    }
    this.draw();
  }

  /** The picture to draw: `key` names the layer and CPGM; `picture(scale)` fetches it. */
  setPicture(key) {
    if (key !== this.pictureKey) this.failed.clear();
    this.pictureKey = key;
    this.draw();
  }

  setOverlay(overlay) {
    this.overlay = overlay;
    this.draw();
  }

  /** "none" (clicks place points), "rectangle" (drag) or "polygon" (click each vertex). */
  setTool(tool) {
    this.tool = tool;
    this.sketch = null;
    this.canvas.dataset.tool = tool;
    this.draw();
  }

  /** Views shown side by side pan and zoom together. */
  follow(view) {
    if (!this.map || !view) return;
    this.view = { ...view };
    this.canvas.dataset.view = JSON.stringify({ ...this.view, dpr: this.dpr });
    this.draw();
  }

  // ------------------------------------------------------------- view
  resize() {
    this.dpr = window.devicePixelRatio || 1;
    const box = this.canvas.parentElement;
    const cssWidth = Math.max(1, Math.floor(box.clientWidth));
    const cssHeight = Math.max(1, Math.floor(box.clientHeight));
    this.canvas.style.width = `${cssWidth}px`;
    this.canvas.style.height = `${cssHeight}px`;
    const width = Math.round(cssWidth * this.dpr);
    const height = Math.round(cssHeight * this.dpr);
    const { width: oldWidth, height: oldHeight } = this.canvas;
    if (width === oldWidth && height === oldHeight) return;
    this.canvas.width = width;
    this.canvas.height = height;
    if (!this.view || oldWidth <= 1 || oldHeight <= 1) {
      this.fit();
    } else {
      // What was in the middle stays there.
      this.pan((width - oldWidth) / 2, (height - oldHeight) / 2);
    }
    this.draw();
  }

  /** The largest level that shows the whole map, centred. */
  fit() {
    if (!this.map) return;
    const margin = 8 * this.dpr;
    const { width, height } = this.canvas;
    let index = 0;
    LEVELS.forEach((z, i) => {
      if (this.map.width * z <= width - 2 * margin && this.map.height * z <= height - 2 * margin) index = i;
    });
    this.setView(index, width / 2, height / 2, this.map.width / 2, this.map.height / 2);
  }

  /** Zoom to level `index` with the grid point (col cx, row cy) at device (px, py). */
  setView(index, px, py, cx, cy) {
    const z = LEVELS[Math.max(0, Math.min(LEVELS.length - 1, index))];
    this.view = { z, bx: Math.round(px - cx * z), by: Math.round(py + cy * z) };
    this.changed();
  }

  zoom(steps, px = this.canvas.width / 2, py = this.canvas.height / 2) {
    if (!this.view) return;
    const { col, row } = this.gridAt(px, py);
    this.setView(LEVELS.indexOf(this.view.z) + steps, px, py, col, row);
  }

  pan(dx, dy) {
    if (!this.view) return;
    this.view = { ...this.view, bx: this.view.bx + Math.round(dx), by: this.view.by + Math.round(dy) };
    this.changed();
  }

  changed() {
    this.canvas.dataset.view = JSON.stringify({ ...this.view, dpr: this.dpr });
    this.draw();
    if (this.handlers.viewChanged) this.handlers.viewChanged(this.view);
  }

  /** Continuous grid coordinates (col, row: cell [r, c] spans [c, c + 1) x [r, r + 1)). */
  gridAt(px, py) {
    const { z, bx, by } = this.view;
    return { col: (px - bx) / z, row: (by - py) / z };
  }

  /** Device position of a continuous grid point (col, row). */
  screenAt(col, row) {
    const { z, bx, by } = this.view;
    return [bx + col * z, by - row * z];
  }

  /** World (x, y) of a continuous grid point: the origin's pose, rotated by its yaw. */
  worldAt(col, row) {
    const { resolution, origin } = this.map;
    const u = col * resolution;
    const v = row * resolution;
    const cos = Math.cos(origin.yaw || 0);
    const sin = Math.sin(origin.yaw || 0);
    return { x: origin.x + u * cos - v * sin, y: origin.y + u * sin + v * cos };
  }

  /** Continuous grid point of a world (x, y). */
  gridOfWorld(x, y) {
    const { resolution, origin } = this.map;
    const dx = x - origin.x;
    const dy = y - origin.y;
    const cos = Math.cos(origin.yaw || 0);
    const sin = Math.sin(origin.yaw || 0);
    return { col: (dx * cos + dy * sin) / resolution, row: (-dx * sin + dy * cos) / resolution };
  }

  /** Continuous grid point of a state point (a cell's centre, or a world point). */
  gridOfPoint(point) {
    if (point.cell) return { col: point.cell[1] + 0.5, row: point.cell[0] + 0.5 };
    return this.gridOfWorld(point.x, point.y);
  }

  // ------------------------------------------------------------- pictures
  /** Scale of the picture for the current zoom: 1, or the 1/k just below the zoom. */
  pictureScale() {
    return this.view.z >= 1 ? 1 : 1 / Math.ceil(1 / this.view.z - 1e-9);
  }

  picture() {
    if (!this.pictureKey || !this.view) return null;
    const scale = this.pictureScale();
    const wanted = `${this.pictureKey}|${scale}`;
    const exact = this.pictures.get(wanted);
    if (exact) return exact;
    if (!this.loading.has(wanted) && !this.failed.has(wanted)) this.load(wanted, scale);
    // Meanwhile the same layer at another scale, stretched, rather than nothing.
    for (const [name, picture] of this.pictures) {
      if (name.startsWith(`${this.pictureKey}|`)) return picture;
    }
    return null;
  }

  async load(name, scale) {
    this.loading.add(name);
    const key = this.pictureKey;
    try {
      const bitmap = await this.handlers.picture(scale, key);
      if (bitmap) {
        this.pictures.set(name, { bitmap, scale });
        while (this.pictures.size > CACHED_PICTURES) {
          const [oldest, picture] = this.pictures.entries().next().value;
          picture.bitmap.close();
          this.pictures.delete(oldest);
        }
      }
    } catch (exc) {
      this.failed.add(name);
      if (this.handlers.failed) this.handlers.failed(exc);
    } finally {
      this.loading.delete(name);
    }
    this.draw();
  }

  forgetPictures() {
    for (const picture of this.pictures.values()) picture.bitmap.close();
    this.pictures.clear();
  }

  // ------------------------------------------------------------- drawing
  draw() {
    const { ctx, canvas } = this;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = COLOURS.background;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (!this.map || !this.view) return;
    const { z, bx, by } = this.view;
    const picture = this.picture();
    if (picture) this.drawPicture(picture);
    ctx.strokeStyle = COLOURS.outline;
    ctx.lineWidth = 1;
    ctx.strokeRect(bx - 0.5, by - this.map.height * z - 0.5, this.map.width * z + 1, this.map.height * z + 1);
    this.drawOverlay();
  }

  drawPicture({ bitmap, scale }) {
    const { ctx, canvas } = this;
    const { z, bx, by } = this.view;
    const f = z / scale; // device pixels per picture pixel, >= 1 (stretched while another loads)
    const top = by - bitmap.height * f; // the picture's top row is the map's last row
    // Only the visible part, so that a deep zoom never asks for a huge destination.
    const x0 = Math.max(0, Math.floor(-bx / f));
    const y0 = Math.max(0, Math.floor(-top / f));
    const x1 = Math.min(bitmap.width, Math.ceil((canvas.width - bx) / f));
    const y1 = Math.min(bitmap.height, Math.ceil((canvas.height - top) / f));
    if (x1 <= x0 || y1 <= y0) return;
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(bitmap, x0, y0, x1 - x0, y1 - y0, bx + x0 * f, top + y0 * f, (x1 - x0) * f, (y1 - y0) * f);
  }

  drawOverlay() {
    const { ctx } = this;
    const { overlay } = this;
    const dpr = this.dpr;
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    // The smoothed path under the grid path: where they part both show, where
    // they coincide the grid path's cells stay visible.
    // An odd width on a cell centre at a half pixel fills whole pixels: a crisp line.
    if (overlay.smoothed && overlay.smoothed.length > 1) {
      this.polyline(overlay.smoothed.map((p) => this.gridOfWorld(p.x, p.y)), COLOURS.smoothed, 5 * dpr);
    }
    if (overlay.cells && overlay.cells.length) {
      const centres = overlay.cells.map(([r, c]) => ({ col: c + 0.5, row: r + 0.5 }));
      this.polyline(centres, COLOURS.path, 3 * dpr);
    }
    if (overlay.nearest) this.nearestMarker(overlay.nearest);
    (overlay.via || []).forEach((point, index) => this.marker(point, COLOURS.via, String(index + 1)));
    if (overlay.start) this.marker(overlay.start, COLOURS.start);
    if (overlay.goal) this.marker(overlay.goal, COLOURS.goal);
    this.drawSketch();
  }

  drawSketch() {
    const sketch = this.sketch;
    if (!sketch) return;
    const { ctx } = this;
    const points = sketch.kind === "rectangle" ? rectangleCorners(sketch.points[0], sketch.cursor || sketch.points[0])
      : [...sketch.points, ...(sketch.cursor ? [sketch.cursor] : [])];
    ctx.save();
    ctx.setLineDash([6 * this.dpr, 4 * this.dpr]);
    ctx.strokeStyle = COLOURS.sketch;
    ctx.lineWidth = 2 * this.dpr;
    ctx.beginPath();
    points.forEach(({ col, row }, i) => {
      const [x, y] = this.screenAt(col, row);
      if (i === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.closePath();
    ctx.stroke();
    ctx.restore();
  }

  polyline(points, colour, width) {
    const { ctx } = this;
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.beginPath();
    points.forEach(({ col, row }, i) => {
      const [x, y] = this.screenAt(col, row);
      if (i === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    if (points.length === 1) {
      const [x, y] = this.screenAt(points[0].col, points[0].row);
      ctx.lineTo(x + 0.01, y);
    }
    ctx.stroke();
  }

  markerRadius() {
    return Math.max(5, Math.min(9, this.view.z * 0.45)) * this.dpr;
  }

  marker(point, colour, label) {
    const { ctx } = this;
    const { col, row } = this.gridOfPoint(point);
    const [x, y] = this.screenAt(col, row);
    const radius = this.markerRadius();
    if (point.yaw !== null && point.yaw !== undefined) {
      const angle = point.yaw - (this.map.origin.yaw || 0);
      const length = radius + 16 * this.dpr;
      ctx.strokeStyle = colour;
      ctx.lineWidth = 3 * this.dpr;
      ctx.beginPath();
      ctx.moveTo(x, y);
      ctx.lineTo(x + Math.cos(angle) * length, y - Math.sin(angle) * length);
      ctx.stroke();
    }
    ctx.fillStyle = colour;
    ctx.strokeStyle = "rgb(20, 20, 20)";
    ctx.lineWidth = this.dpr;
    ctx.beginPath();
    ctx.arc(x, y, radius, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
    if (label) {
      ctx.fillStyle = "rgb(20, 20, 20)";
      ctx.font = `${Math.round(radius * 1.4)}px sans-serif`;
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.fillText(label, x, y + 0.5);
    }
  }

  nearestMarker(cell) {
    const { ctx } = this;
    const [x, y] = this.screenAt(cell[1] + 0.5, cell[0] + 0.5);
    const radius = this.markerRadius() + 3 * this.dpr;
    ctx.strokeStyle = COLOURS.nearest;
    ctx.lineWidth = 3 * this.dpr;
    ctx.beginPath();
    ctx.arc(x, y, radius, 0, 2 * Math.PI);
    ctx.moveTo(x - radius * 1.6, y);
    ctx.lineTo(x + radius * 1.6, y);
    ctx.moveTo(x, y - radius * 1.6);
    ctx.lineTo(x, y + radius * 1.6);
    ctx.stroke();
  }

  // ------------------------------------------------------------- input
  bindEvents() {
    const canvas = this.canvas;
    canvas.addEventListener("pointerdown", (event) => this.pointerDown(event));
    canvas.addEventListener("pointermove", (event) => this.pointerMove(event));
    canvas.addEventListener("pointerup", (event) => this.pointerUp(event));
    canvas.addEventListener("pointercancel", () => { this.pointer = null; });
    canvas.addEventListener("pointerleave", () => {
      if (!this.pointer && this.handlers.cursor) this.handlers.cursor(null);
    });
    canvas.addEventListener("wheel", (event) => {
      event.preventDefault();
      const [px, py] = this.devicePoint(event);
      this.zoom(event.deltaY < 0 ? 1 : -1, px, py);
    }, { passive: false });
    canvas.addEventListener("keydown", (event) => this.key(event));
  }

  devicePoint(event) {
    const box = this.canvas.getBoundingClientRect();
    return [(event.clientX - box.left) * this.dpr, (event.clientY - box.top) * this.dpr];
  }

  /** The start or goal marker under device point (px, py), if any. */
  markerAt(px, py) {
    for (const which of ["goal", "start"]) {
      const point = this.overlay[which];
      if (!point) continue;
      const { col, row } = this.gridOfPoint(point);
      const [x, y] = this.screenAt(col, row);
      if (Math.hypot(px - x, py - y) <= MARKER_HIT_PX * this.dpr) return which;
    }
    return null;
  }

  pointerDown(event) {
    if (!this.view || event.button !== 0) return;
    const [px, py] = this.devicePoint(event);
    const marker = this.tool === "none" ? this.markerAt(px, py) : null;
    this.pointer = { px, py, lastX: px, lastY: py, moved: false, marker };
    if (this.tool === "rectangle") {
      const corner = snapped(this.gridAt(px, py));
      this.sketch = { kind: "rectangle", points: [corner], cursor: corner };
    }
    this.canvas.setPointerCapture(event.pointerId);
  }

  pointerMove(event) {
    if (!this.view) return;
    const [px, py] = this.devicePoint(event);
    const pointer = this.pointer;
    if (pointer) {
      if (!pointer.moved && Math.hypot(px - pointer.px, py - pointer.py) > CLICK_SLOP_PX * this.dpr) {
        pointer.moved = true;
      }
      if (pointer.moved && pointer.marker) {
        this.handlers.yaw(pointer.marker, this.yawTowards(pointer.marker, px, py), false);
      } else if (this.tool === "rectangle" && this.sketch) {
        this.sketch.cursor = snapped(this.gridAt(px, py));
        this.draw();
      } else if (pointer.moved) {
        this.pan(px - pointer.lastX, py - pointer.lastY);
      }
      pointer.lastX = px;
      pointer.lastY = py;
    } else if (this.tool === "polygon" && this.sketch) {
      this.sketch.cursor = this.gridAt(px, py);
      this.draw();
    }
    this.reportCursor(px, py);
  }

  /** A polygon's next vertex; a click on its first vertex (or Enter) closes it. */
  addVertex(point) {
    const sketch = this.sketch || { kind: "polygon", points: [], cursor: null };
    const first = sketch.points[0];
    if (first && sketch.points.length >= 3) {
      const [fx, fy] = this.screenAt(first.col, first.row);
      const [x, y] = this.screenAt(point.col, point.row);
      if (Math.hypot(fx - x, fy - y) <= MARKER_HIT_PX * this.dpr) {
        this.closePolygon();
        return;
      }
    }
    sketch.points.push(point);
    this.sketch = sketch;
    this.draw();
  }

  closePolygon() {
    const sketch = this.sketch;
    this.sketch = null;
    this.draw();
    if (sketch && sketch.points.length >= 3) this.handlers.drawn({ kind: "polygon", points: sketch.points });
  }

  pointerUp(event) {
    const pointer = this.pointer;
    this.pointer = null;
    if (!pointer || !this.view) return;
    const [px, py] = this.devicePoint(event);
    if (this.tool === "rectangle") {
      const sketch = this.sketch;
      this.sketch = null;
      const corners = sketch ? rectangleCorners(sketch.points[0], snapped(this.gridAt(px, py))) : [];
      if (corners.length && corners[0].col !== corners[2].col && corners[0].row !== corners[2].row) {
        this.handlers.drawn({ kind: "rectangle", points: corners });
      }
      this.draw();
      return;
    }
    if (this.tool === "polygon") {
      if (!pointer.moved) this.addVertex(this.gridAt(px, py));
      return;
    }
    if (pointer.moved && pointer.marker) {
      this.handlers.yaw(pointer.marker, this.yawTowards(pointer.marker, px, py), true);
    } else if (!pointer.moved) {
      const { col, row } = this.gridAt(px, py);
      this.handlers.click({ cell: [Math.floor(row), Math.floor(col)], shift: event.shiftKey });
    }
  }

  /** World yaw from a marker to device point (px, py). */
  yawTowards(which, px, py) {
    const { col, row } = this.gridOfPoint(this.overlay[which]);
    const [x, y] = this.screenAt(col, row);
    const angle = Math.atan2(-(py - y), px - x) + (this.map.origin.yaw || 0);
    return Number(Math.atan2(Math.sin(angle), Math.cos(angle)).toFixed(4));
  }

  reportCursor(px, py) {
    if (!this.handlers.cursor) return;
    const { col, row } = this.gridAt(px, py);
    const cell = [Math.floor(row), Math.floor(col)];
    const inside = cell[0] >= 0 && cell[1] >= 0 && cell[0] < this.map.height && cell[1] < this.map.width;
    this.handlers.cursor({ ...this.worldAt(col, row), cell, inside });
  }

  key(event) {
    if (this.sketch && event.key === "Escape") {
      this.sketch = null;
      this.draw();
      event.preventDefault();
      return;
    }
    if (this.sketch && this.sketch.kind === "polygon" && event.key === "Enter") {
      this.closePolygon();
      event.preventDefault();
      return;
    }
    const step = 48 * this.dpr;
    const moves = { ArrowLeft: [step, 0], ArrowRight: [-step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
    if (moves[event.key]) {
      this.pan(...moves[event.key]);
    } else if (event.key === "+" || event.key === "=") {
      this.zoom(1);
    } else if (event.key === "-" || event.key === "_") {
      this.zoom(-1);
    } else if (event.key === "0") {
      this.fit();
    } else {
      return;
    }
    event.preventDefault();
  }
}

/** A grid point on the nearest cell corner: a drawn rectangle covers whole cells. */
function snapped({ col, row }) {
  return { col: Math.round(col), row: Math.round(row) };
}

/** The four corners of the rectangle spanned by grid points a and b, counter-clockwise. */
function rectangleCorners(a, b) {
  const c0 = Math.min(a.col, b.col);
  const c1 = Math.max(a.col, b.col);
  const r0 = Math.min(a.row, b.row);
  const r1 = Math.max(a.row, b.row);
  return [{ col: c0, row: r0 }, { col: c1, row: r0 }, { col: c1, row: r1 }, { col: c0, row: r1 }];
}

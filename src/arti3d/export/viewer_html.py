"""``viewer.html``: one self-contained offline page with the 3D part and axis beside the video frame.

Frame of the 3D view: glTF's (metres, +Y up, the camera at the origin looking along -Z; see
:func:`arti3d.conventions.camera_to_gltf`). The page holds no external resource at all (no CDN, no fonts):
a small canvas viewer written here draws the part polygon (its state at the selected frame, filled, with
faint ghosts of the other states), the axis (blue rotation / pink translation, a dot at the end its
direction points to), the backdrop rectangle of the image and the camera's frustum. It opens on a
three-quarter view; drag to orbit, wheel to zoom, double-click for the three-quarter view again, and the
"video view" button looks from the camera. A frame slider (and a play button) selects an analysed frame:
beside the 3D view it shows that frame with the overlay of ``overlay.mp4`` and the angle (degrees) or
displacement (metres). ``viewer.html#frame=K`` opens on embedded frame K. Below them, each articulation's
angle or displacement over time (the curves of ``motion.png``, :mod:`arti3d.export.motion_plot`), with its
moving window shaded and a marker at the selected frame.

To keep the file small, at most :data:`MAX_EMBEDDED_FRAMES` frames, evenly spread over the analysed ones,
are embedded as JPEG data URIs, downscaled to :data:`MAX_SIDE_PX` pixels on the longer side. A result
without articulations still gets a page: its frames and detections, and a line saying that no articulation
was found. The data are one JSON document in ``<script type="application/json" id="arti3d-data">``.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from arti3d.conventions import camera_to_gltf
from arti3d.export.descriptions import format_value
from arti3d.export.frames import FrameProvider, export_times_s
from arti3d.export.motion_plot import motion_series
from arti3d.export.overlay_video import KIND_RGB, draw_overlay
from arti3d.export.part_geometry import PartModel, backdrop_quad, build_part_model
from arti3d.io.atomic import write_text_atomic
from arti3d.results import VideoResult

__all__ = ["MAX_EMBEDDED_FRAMES", "MAX_SIDE_PX", "VIEWER_NAME", "embedded_positions", "viewer_data", "write_viewer"]

VIEWER_NAME = "viewer.html"
MAX_EMBEDDED_FRAMES = 48
MAX_SIDE_PX = 320
JPEG_QUALITY = 80
_DECIMALS = 5


def embedded_positions(n_frames: int, cap: int = MAX_EMBEDDED_FRAMES) -> list[int]:
    """Positions (into ``video.frame_indices``) of the embedded frames: all, or ``cap`` evenly spread ones."""
    if n_frames <= cap:
        return list(range(n_frames))
    return sorted({int(round(x)) for x in np.linspace(0, n_frames - 1, cap)})


def _data_uri(rgb: np.ndarray) -> str:
    h, w = rgb.shape[:2]
    s = min(1.0, MAX_SIDE_PX / max(h, w))
    if s < 1.0:
        rgb = cv2.resize(rgb, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("JPEG encoding of a viewer frame failed")
    return "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _pts(points: np.ndarray) -> list[list[float]]:
    return np.round(camera_to_gltf(points), _DECIMALS).tolist()


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#" + "".join(f"{c:02x}" for c in rgb)


def _part_data(result: VideoResult, part: PartModel, positions: list[int]) -> dict[str, Any]:
    art = part.articulation
    frames = np.asarray(art.frames)
    polygons, labels = [], []
    for pos in positions:
        f = result.video.frame_indices[pos]
        j = int(np.clip(np.searchsorted(frames, f, side="right") - 1, 0, len(frames) - 1))
        polygons.append(_pts(part.vertices_at(j)))
        inside = frames[0] <= f <= frames[-1]
        value = format_value(art.values_deg_or_m[j], "deg" if art.kind == "rotation" else "m")  # never -0.0
        labels.append(value if inside else "outside the track")
    return {"track_id": art.track_id, "kind": art.kind, "colour": _hex(KIND_RGB[art.kind]),
            "axis": _pts(part.axis_segment_m()), "pivot": _pts(part.pivot_m[None])[0],
            "polygons": polygons, "labels": labels}


def viewer_data(result: VideoResult, frames: FrameProvider) -> dict[str, Any]:
    """The JSON document the page embeds (frames as data URIs, 3D in the glTF frame, metres)."""
    n = len(result.video.frame_indices)
    positions = embedded_positions(n)
    parts = [p for p in (build_part_model(result, a) for a in result.articulations) if p is not None]
    depth = max(1.0, 1.25 * max((p.max_depth_m for p in parts), default=2.0))
    quad, _ = backdrop_quad(result.camera, depth)
    cam = result.camera
    clock = export_times_s(result.video)
    if not result.articulations:
        message = "No articulation was found in this video: frames and detections only."
    elif not parts:
        message = "Articulations were found, but none could be placed in 3D."
    else:
        message = ""
    return {
        "source": result.video.source, "width": cam.width, "height": cam.height,
        "yfov_rad": float(2.0 * np.arctan(cam.height / (2.0 * cam.fy))),
        "frames": [{"position": p, "index": result.video.frame_indices[p],
                    "time_s": round(float(clock[p]), 6),
                    "image": _data_uri(draw_overlay(frames(p), result, p))} for p in positions],
        "backdrop": _pts(quad), "parts": [_part_data(result, p, positions) for p in parts], "message": message,
        "curves": [{"track_id": c.track_id, "kind": c.kind, "unit": c.unit, "title": c.title,
                    "colour": _hex(KIND_RGB[c.kind]),  # type: ignore[index]
                    "t": [round(t, 6) for t in c.times_s], "v": [round(v, _DECIMALS) for v in c.values],
                    "moving": None if c.moving_s is None else [round(c.moving_s[0], 6), round(c.moving_s[1], 6)]}
                   for c in motion_series(result)],
        "duration_s": round(float(clock[-1]) if len(clock) else 0.0, 6),
    }


def write_viewer(result: VideoResult, outdir: Path, frames: FrameProvider) -> list[Path]:
    """Write ``outdir/viewer.html`` atomically and return ``[path]``; ``[]`` when there are no frames."""
    if not result.video.frame_indices:
        return []
    data = json.dumps(viewer_data(result, frames), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = _PAGE.replace("__TITLE__", html.escape(Path(result.video.source).name or "arti3d")).replace(
        "__DATA__", data)
    return [write_text_atomic(Path(outdir) / VIEWER_NAME, page)]


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>arti3d: __TITLE__</title>
<style>
body { font-family: sans-serif; margin: 12px; background: #fafafa; color: #222; }
#panes { display: flex; gap: 12px; align-items: flex-start; flex-wrap: wrap; }
canvas { background: #fff; border: 1px solid #ccc; cursor: grab; }
#frame { border: 1px solid #ccc; max-width: 480px; width: 480px; image-rendering: auto; }
#controls { margin: 8px 0; display: flex; gap: 8px; align-items: center; }
#slider { width: 480px; }
.label { font-size: 14px; margin: 2px 0; }
#message { color: #a33; }
</style>
</head>
<body>
<h3>arti3d: __TITLE__</h3>
<div id="message"></div>
<div id="controls"><button id="play">play</button><button id="videoview">video view</button>
<input id="slider" type="range" min="0" value="0">
<span id="frameinfo"></span></div>
<div id="panes"><canvas id="view" width="560" height="420"></canvas>
<div><img id="frame" alt="analysed frame"><div id="labels"></div></div></div>
<div id="curves"></div>
<p class="label">3D: metres, +Y up, camera at the origin looking along -Z. Drag to orbit, wheel to zoom,
double-click for the three-quarter view.</p>
<script type="application/json" id="arti3d-data">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("arti3d-data").textContent);
const cv = document.getElementById("view"), g = cv.getContext("2d");
const slider = document.getElementById("slider"), img = document.getElementById("frame");
slider.max = Math.max(D.frames.length - 1, 0);
document.getElementById("message").textContent = D.message;
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };
let target = [0, 0, -2];
if (D.parts.length) {
  const pts = D.parts.flatMap((p) => p.polygons.flat());
  target = [0, 1, 2].map((k) => pts.reduce((s, q) => s + q[k], 0) / pts.length);
}
const view = {};
function resetView(fromCamera) {
  const d = norm(sub([0, 0, 0], target));
  view.yaw = Math.atan2(d[0], d[2]) + (fromCamera ? 0 : 0.6);
  view.pitch = Math.asin(d[1]) + (fromCamera ? 0 : 0.35);
  view.dist = Math.hypot(target[0], target[1], target[2]) * (fromCamera ? 1 : 1.3);
}
resetView(false);
function project(p) {
  const c = Math.cos(view.pitch);
  const eye = [target[0] + view.dist * Math.sin(view.yaw) * c, target[1] + view.dist * Math.sin(view.pitch),
               target[2] + view.dist * Math.cos(view.yaw) * c];
  const f = norm(sub(target, eye)), r = norm(cross(f, [0, 1, 0])), u = cross(r, f);
  const q = sub(p, eye), z = dot(q, f);
  if (z < 1e-3) return null;
  const F = cv.height / 2 / Math.tan(D.yfov_rad / 2);
  return [cv.width / 2 + F * dot(q, r) / z, cv.height / 2 - F * dot(q, u) / z];
}
function path(points, close) {
  const s = points.map(project);
  if (s.some((x) => x === null)) return false;
  g.beginPath(); g.moveTo(s[0][0], s[0][1]);
  for (const x of s.slice(1)) g.lineTo(x[0], x[1]);
  if (close) g.closePath();
  return true;
}
function draw() {
  const k = Number(slider.value);
  g.clearRect(0, 0, cv.width, cv.height);
  g.lineWidth = 1; g.strokeStyle = "#bbb";
  for (const c of D.backdrop) { if (path([[0, 0, 0], c], false)) g.stroke(); }
  if (path(D.backdrop, true)) g.stroke();
  for (const p of D.parts) {
    g.strokeStyle = p.colour; g.globalAlpha = 0.15;
    p.polygons.forEach((poly, i) => { if (i !== k && path(poly, true)) g.stroke(); });
    g.globalAlpha = 0.45; g.fillStyle = p.colour;
    if (path(p.polygons[k], true)) { g.fill(); g.globalAlpha = 1; g.lineWidth = 1.5; g.stroke(); }
    g.globalAlpha = 1; g.lineWidth = 4;
    if (path(p.axis, false)) g.stroke();
    const e = project(p.axis[1]);
    if (e) { g.fillStyle = p.colour; g.beginPath(); g.arc(e[0], e[1], 5, 0, 2 * Math.PI); g.fill(); }
  }
  g.lineWidth = 1;
  if (!D.parts.length) { g.fillStyle = "#a33"; g.font = "14px sans-serif"; g.fillText("no 3D part", 10, 20); }
}
function show() {
  const k = Number(slider.value), fr = D.frames[k];
  if (!fr) return;
  img.src = fr.image;
  document.getElementById("frameinfo").textContent =
    "frame " + fr.index + " (t = " + fr.time_s.toFixed(3) + " s, " + (k + 1) + "/" + D.frames.length + ")";
  const box = document.getElementById("labels"); box.textContent = "";
  for (const p of D.parts) {
    const div = document.createElement("div"); div.className = "label"; div.style.color = p.colour;
    div.textContent = "#" + p.track_id + " " + p.kind + ": " + p.labels[k]; box.appendChild(div);
  }
  draw();
  drawCurves();
}
const curveCanvases = D.curves.map((c) => {
  const holder = document.getElementById("curves");
  const title = document.createElement("div"); title.className = "label"; title.style.color = c.colour;
  title.textContent = c.title + (c.moving ? " (shaded: moving)" : ""); holder.appendChild(title);
  const el = document.createElement("canvas"); el.width = 1052; el.height = 160; el.className = "curve";
  holder.appendChild(el); return el;
});
function drawCurves() {
  const k = Number(slider.value), fr = D.frames[k];
  D.curves.forEach((c, i) => {
    const el = curveCanvases[i], q = el.getContext("2d"), L = 60, R = el.width - 10, T = 10, B = el.height - 25;
    const lo = Math.min(0, ...c.v), hi = Math.max(0, ...c.v);
    const pad = 0.08 * Math.max(hi - lo, c.unit === "deg" ? 1 : 0.01);
    const tmax = Math.max(D.duration_s, c.t[c.t.length - 1], 1e-3);
    const X = (t) => L + (t / tmax) * (R - L), Y = (v) => B - (v - lo + pad) / (hi - lo + 2 * pad) * (B - T);
    q.clearRect(0, 0, el.width, el.height);
    if (c.moving) {
      q.fillStyle = c.colour; q.globalAlpha = 0.15;
      q.fillRect(X(c.moving[0]), T, X(c.moving[1]) - X(c.moving[0]), B - T); q.globalAlpha = 1;
    }
    q.strokeStyle = "#999"; q.lineWidth = 1; q.strokeRect(L, T, R - L, B - T);
    q.beginPath(); q.moveTo(L, Y(0)); q.lineTo(R, Y(0)); q.stroke();
    q.fillStyle = "#444"; q.font = "11px sans-serif";
    q.fillText(hi.toFixed(c.unit === "deg" ? 1 : 3) + " " + c.unit, 2, Y(hi) + 4);
    q.fillText(lo.toFixed(c.unit === "deg" ? 1 : 3) + " " + c.unit, 2, Y(lo) + 4);
    q.fillText("0 s", L - 6, B + 15); q.fillText(tmax.toFixed(2) + " s", R - 40, B + 15);
    q.strokeStyle = c.colour; q.lineWidth = 2; q.beginPath();
    c.t.forEach((t, j) => { if (j === 0) q.moveTo(X(t), Y(c.v[j])); else q.lineTo(X(t), Y(c.v[j])); });
    q.stroke();
    if (fr) {
      q.strokeStyle = "#222"; q.lineWidth = 1;
      q.beginPath(); q.moveTo(X(fr.time_s), T); q.lineTo(X(fr.time_s), B); q.stroke();
    }
  });
}
slider.addEventListener("input", show);
let drag = null;
cv.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", (e) => {
  if (!drag) return;
  view.yaw -= (e.clientX - drag[0]) * 0.01;
  view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY]; draw();
});
cv.addEventListener("wheel", (e) => { e.preventDefault(); view.dist *= Math.exp(e.deltaY * 0.001); draw(); });
cv.addEventListener("dblclick", () => { resetView(false); draw(); });
document.getElementById("videoview").addEventListener("click", () => { resetView(true); draw(); });
let timer = null;
document.getElementById("play").addEventListener("click", (e) => {
  if (timer) { clearInterval(timer); timer = null; e.target.textContent = "play"; return; }
  e.target.textContent = "pause";
  timer = setInterval(() => { slider.value = (Number(slider.value) + 1) % D.frames.length; show(); }, 150);
});
const m = /frame=(\\d+)/.exec(window.location.hash);
if (m) slider.value = Math.min(Number(m[1]), D.frames.length - 1);
show();
</script>
</body>
</html>
"""

"""Report an :class:`~arti3d.eval.evaluation.EvalReport`: text tables, ``metrics.json``, PR-curve PNGs.

Units: tables print AUROC and AP as percentages (the paper's Tables 1-2), angles in degrees and
distances in centimetres; ``metrics.json`` keeps fractions, degrees and metres. The PR curves are drawn
with OpenCV (already a dependency) on a 640x480 canvas: recall on x, precision on y, one curve per level.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from arti3d.eval.evaluation import EvalReport
from arti3d.eval.matching import LEVELS
from arti3d.io.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from arti3d.results import MOTION_TYPES

__all__ = ["format_tables", "render_pr_curve", "write_report"]

PAPER_LEVELS = ("bbox", "bbox+axis", "bbox+axis+normal")
#: The per-clip table is printed for at most this many clips (it is always in metrics.json).
PER_CLIP_MAX = 20
#: BGR colours of the levels' curves.
LEVEL_COLOURS = {"bbox": (200, 130, 0), "bbox+axis": (75, 25, 230), "bbox+normal": (60, 180, 75),
                 "bbox+axis+normal": (0, 0, 0)}


def _pct(value: float | None) -> str:
    return "  -  " if value is None else f"{100.0 * value:5.1f}"


def _paper_table(report: EvalReport) -> list[str]:
    cov = report.coverage
    rec = report.recognition
    score = "" if report.config.score == "raw" else ", ranked by the video score"
    head = (f"protocol {report.config.protocol}{score}: {cov.frames} frames of {cov.clips}/{cov.gt_clips} clips "
            f"({rec.positives} positive, {rec.negatives} negative); npos rotation {report.ap.npos['rotation']}, "
            f"translation {report.ap.npos['translation']}")
    cols = " ".join(f"{lv:>9}" for lv in ("bbox", "+axis", "+normal"))
    lines = [head, "", f"{'':<8} {'AUROC':>6} | {'Rotation':^29} | {'Translation':^29}",
             f"{'':<8} {'':>6} | {cols} | {cols}"]
    vals = [f"{_pct(report.ap.ap[k][lv]):>9}" for k in MOTION_TYPES for lv in PAPER_LEVELS]
    lines.append(f"{'arti3d':<8} {_pct(rec.auroc):>6} | {' '.join(vals[:3])} | {' '.join(vals[3:])}")
    lines.append("(+normal = bbox+axis+normal; AP with bbox+normal only: rotation "
                 f"{_pct(report.ap.ap['rotation']['bbox+normal']).strip()}, translation "
                 f"{_pct(report.ap.ap['translation']['bbox+normal']).strip()})")
    return lines


def _fmt(stats: Any, key: str, scale: float = 1.0, digits: int = 1) -> str:
    value = stats.get(key) if isinstance(stats, dict) else None
    return "-" if value is None else f"{scale * value:.{digits}f}"


def _table_3d(summary: dict[str, Any]) -> list[str]:
    lines = ["", f"3D (synthetic ground truth): {summary['n_gt']} articulations, {summary['n_matched']} matched, "
             f"type accuracy {_fmt(summary, 'type_accuracy', 100)} %, {summary['false_articulations']} unmatched "
             f"predictions, {summary['negative_clips_with_articulation']}/{summary['negative_clips']} negative "
             "clips with an articulation", "",
             f"{'type':<12} {'metric':<22} {'n':>4} {'mean':>8} {'median':>8} {'<=t1 %':>7} {'<=t2 %':>7}"]
    rows = [("rotation", "axis direction (deg)", "axis_direction_deg", 1.0, ("5deg", "10deg")),
            ("rotation", "axis position (cm)", "axis_position_m", 100.0, ("0.05m", "0.1m")),
            ("rotation", "angle RMSE (deg)", "angle_rmse_deg", 1.0, ("5deg", "10deg")),
            ("rotation", "moving-frames IoU", "moving_iou", 1.0, ("0.5",)),
            ("translation", "axis direction (deg)", "axis_direction_deg", 1.0, ("5deg", "10deg")),
            ("translation", "displacement RMSE (cm)", "displacement_rmse_m", 100.0, ("0.05m", "0.1m")),
            ("translation", "moving-frames IoU", "moving_iou", 1.0, ("0.5",))]
    for kind, label, key, scale, thresholds in rows:
        stats = summary[kind].get(key, {})
        fracs = [_fmt(stats, f"{'at_least' if key == 'moving_iou' else 'within'}_{t}", 100) for t in thresholds]
        fracs += [""] * (2 - len(fracs))
        lines.append(f"{kind:<12} {label:<22} {stats.get('n', 0):>4} {_fmt(stats, 'mean', scale, 2):>8} "
                     f"{_fmt(stats, 'median', scale, 2):>8} {fracs[0]:>7} {fracs[1]:>7}")
    lines.append("(t1/t2: 5/10 deg, 5/10 cm; moving IoU: fraction >= 0.5)")
    return lines


def _part_and_clips(report: EvalReport) -> list[str]:
    lines = []
    ap = report.ap
    if ap.part_ap is not None:
        lines.append(f"class-agnostic part AP (bbox, every detection with score >= "
                     f"{report.config.match.part_score_min:g} counted as a part): {_pct(ap.part_ap).strip()} "
                     f"({ap.part_npos} parts, {ap.part_detections} detections)")
    if 0 < len(report.per_clip) <= PER_CLIP_MAX:
        width = max(len(c) for c in report.per_clip)
        lines += ["", f"{'clip':<{width}}  matched parts: {'bbox':>7} {'+axis':>7} {'any type':>8}"]
        for clip, m in report.per_clip.items():
            any_type = "-" if m.any_type is None else f"{m.any_type}/{m.parts}"
            lines.append(f"{clip:<{width}}  {'':<14} {f'{m.bbox}/{m.parts}':>7} {f'{m.axis}/{m.parts}':>7} "
                         f"{any_type:>8}")
    return [""] + lines if lines else []


def format_tables(report: EvalReport) -> str:
    """The paper-style table (AUROC, AP x 100), the class-agnostic part AP (strict), matched parts per clip
    (up to ``PER_CLIP_MAX`` clips) and, with 3D ground truth, the 3D table."""
    lines = _paper_table(report) + _part_and_clips(report)
    if report.metrics3d is not None:
        lines += _table_3d(report.metrics3d.summary)
    return "\n".join(lines) + "\n"


def render_pr_curve(curves: dict[str, tuple[list[float], list[float]]], title: str,
                    ap: dict[str, float | None]) -> np.ndarray:
    """A (480, 640, 3) BGR uint8 plot of precision against recall, one curve per level."""
    img = np.full((480, 640, 3), 255, dtype=np.uint8)
    x0, y0, x1, y1 = 70, 430, 610, 50  # plot area: recall 0..1 -> x0..x1, precision 0..1 -> y0..y1

    def to_px(r: float, p: float) -> tuple[int, int]:
        return (int(round(x0 + r * (x1 - x0))), int(round(y0 + p * (y1 - y0))))

    for t in np.linspace(0.0, 1.0, 6):
        cv2.line(img, to_px(t, 0), to_px(t, 1), (225, 225, 225), 1)
        cv2.line(img, to_px(0, t), to_px(1, t), (225, 225, 225), 1)
        cv2.putText(img, f"{t:.1f}", (to_px(t, 0)[0] - 12, y0 + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        cv2.putText(img, f"{t:.1f}", (x0 - 35, to_px(0, t)[1] + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    cv2.rectangle(img, to_px(0, 1), to_px(1, 0), (0, 0, 0), 1)
    cv2.putText(img, title, (x0, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "recall", (x1 - 50, y0 + 40), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "precision", (5, y1 - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    for i, level in enumerate(LEVELS):
        colour = LEVEL_COLOURS[level]
        if level in curves:
            prec, rec = curves[level]
            pts = np.array([to_px(0.0, prec[0])] + [to_px(r, p) for p, r in zip(prec, rec, strict=True)],
                           dtype=np.int32)
            cv2.polylines(img, [pts], False, colour, 5 - i, cv2.LINE_AA)  # thinner on top: overlaps stay visible
        value = ap.get(level)
        label = f"{level}: AP {'-' if value is None else f'{100 * value:.1f}'}"
        cv2.putText(img, label, (x0 + 12, y0 - 75 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1,
                    cv2.LINE_AA)
    return img


def write_report(report: EvalReport, out_dir: str | Path) -> list[Path]:
    """Write ``metrics.json``, ``tables.txt`` and ``pr_<type>.png`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    written = [write_json_atomic(out / "metrics.json", report.to_dict()),
               write_text_atomic(out / "tables.txt", format_tables(report))]
    for kind in MOTION_TYPES:
        img = render_pr_curve(report.ap.curves[kind], f"{kind} ({report.config.protocol} protocol)",
                              report.ap.ap[kind])
        ok, buf = cv2.imencode(".png", img)
        if not ok:
            raise RuntimeError("OpenCV failed to encode the PR curve as PNG")
        written.append(write_bytes_atomic(out / f"pr_{kind}.png", buf.tobytes()))
    return written

"""Charades selection (paper supplement, "Annotating Charades Dataset"): from the Charades CSV annotations, the
windows around the eight opening/closing actions, split into 3 s mini-clips. Times in seconds.

CSV format (``Charades_v1_test.csv``): columns include ``id``, ``actions`` (``"c008 1.20 11.70;c113 12.30 18.30"``,
class id, start s, end s, separated by ``;``) and ``length`` (video duration in s). For each selected action,
the window is its middle ± 7.5 s, cut to the video, and started no earlier than the previous window's end (the
supplement's example: middles 6.45 and 15.3 give windows 0-13.95 and 13.95-22.8); a window left empty is
dropped. Each window gives as many whole 3 s mini-clips as fit from its start; a remainder shorter than 3 s is
dropped. :func:`mine_charades` cuts them from the videos with the clip writer of :mod:`arti3d.mine.clips`.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arti3d.errors import InputError
from arti3d.io.documents import read_text_document
from arti3d.io.video import open_video
from arti3d.mine.clips import ClipAssembler, ClipConfig, ClipPlan, write_clip
from arti3d.mine.shots import Shot

#: What a Charades id may look like (they name files: no separators, no "..").
_SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,127}")

__all__ = ["CHARADES_ARTICULATION_CLASSES", "CharadesAction", "CharadesVideo", "MiniClip", "Window",
           "mine_charades", "read_charades_csv", "select_windows", "split_windows"]

#: The eight Charades classes of the paper (class id -> name, from Charades_v1_classes.txt).
CHARADES_ARTICULATION_CLASSES: Mapping[str, str] = {
    "c006": "Closing a door", "c008": "Opening a door",
    "c046": "Closing a laptop", "c048": "Opening a laptop",
    "c112": "Closing a closet/cabinet", "c113": "Opening a closet/cabinet",
    "c142": "Closing a refrigerator", "c143": "Opening a refrigerator",
}


@dataclass(frozen=True, slots=True)
class CharadesAction:
    """One annotated action: class id and its interval in seconds."""

    action_class: str
    start_s: float
    end_s: float

    @property
    def middle_s(self) -> float:
        """Middle of the interval (s)."""
        return 0.5 * (self.start_s + self.end_s)


@dataclass(frozen=True, slots=True)
class CharadesVideo:
    """A CSV row: video id, duration (s) and actions."""

    video_id: str
    length_s: float
    actions: tuple[CharadesAction, ...]


@dataclass(frozen=True, slots=True)
class Window:
    """A selected window around one action (s)."""

    video_id: str
    window_id: int
    start_s: float
    end_s: float
    action: CharadesAction


@dataclass(frozen=True, slots=True)
class MiniClip:
    """A 3 s mini-clip of a window (s)."""

    video_id: str
    window_id: int
    start_s: float
    end_s: float
    action_class: str


def _parse_actions(text: str, where: str) -> tuple[CharadesAction, ...]:
    actions = []
    for part in (p.strip() for p in text.split(";")):
        if not part:
            continue
        fields = part.split()
        try:
            if len(fields) != 3:
                raise ValueError("expected 'cNNN start end'")
            start, end = float(fields[1]), float(fields[2])
            if not (math.isfinite(start) and math.isfinite(end)):
                raise ValueError("times must be finite seconds")
        except ValueError as exc:
            raise InputError(f"{where}: bad action {part[:80]!r} ({exc})") from None
        actions.append(CharadesAction(fields[0], start, end))
    return tuple(actions)


def read_charades_csv(path: str | os.PathLike[str]) -> list[CharadesVideo]:
    """Rows of a Charades annotation CSV (needs the ``id``, ``actions`` and ``length`` columns)."""
    p = Path(path)
    text = read_text_document(p, "Charades CSV file")
    try:
        return _read_rows(p, csv.DictReader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise InputError(f"{p}: not a readable CSV file ({exc})") from None


def _read_rows(p: Path, reader: csv.DictReader[str]) -> list[CharadesVideo]:
    missing = {"id", "actions", "length"} - set(reader.fieldnames or ())
    if missing:
        raise InputError(f"{p}: missing Charades columns {sorted(missing)} (have {reader.fieldnames})")
    videos = []
    for line, row in enumerate(reader, start=2):
        where = f"{p}: line {line}"
        try:
            length = float(row["length"])
        except (TypeError, ValueError):
            raise InputError(f"{where}: 'length' must be a number. Got {row['length']!r}") from None
        video_id = row["id"] or ""
        if not _SAFE_ID.fullmatch(video_id):
            raise InputError(f"{where}: id {video_id[:60]!r} is not a plain video name (letters, digits, '_' "
                             "and '-'; it names <id>.mp4 in the video folders and the clips written)")
        if not math.isfinite(length) or length < 0:
            raise InputError(f"{where}: 'length' must be a finite duration >= 0 s. Got {row['length']!r}")
        videos.append(CharadesVideo(video_id, length, _parse_actions(row["actions"] or "", where)))
    return videos


def select_windows(video: CharadesVideo, classes: Iterable[str] = CHARADES_ARTICULATION_CLASSES,
                   half_window_s: float = 7.5) -> list[Window]:
    """Non-overlapping windows (middle ± ``half_window_s``) around the actions of ``classes``, in time order."""
    wanted = set(classes)
    chosen = sorted((a for a in video.actions if a.action_class in wanted), key=lambda a: (a.middle_s, a.start_s))
    windows: list[Window] = []
    for action in chosen:
        start = max(0.0, action.middle_s - half_window_s)
        end = min(video.length_s, action.middle_s + half_window_s)
        if windows:
            start = max(start, windows[-1].end_s)
        if end > start:
            windows.append(Window(video.video_id, len(windows), start, end, action))
    return windows


def split_windows(windows: Sequence[Window], clip_s: float = 3.0) -> list[MiniClip]:
    """Whole ``clip_s`` mini-clips from the start of each window; shorter remainders are dropped."""
    clips = []
    for w in windows:
        for k in range(math.floor((w.end_s - w.start_s) / clip_s + 1e-9)):
            start = w.start_s + k * clip_s
            clips.append(MiniClip(w.video_id, w.window_id, start, start + clip_s, w.action.action_class))
    return clips


def _find_video(video_id: str, folders: Sequence[Path]) -> Path | None:
    for folder in folders:
        for suffix in (".mp4", ".avi", ".mkv", ".webm", ".mov"):
            if (folder / f"{video_id}{suffix}").is_file():
                return folder / f"{video_id}{suffix}"
    return None


def mine_charades(csv_path: str | os.PathLike[str], video_folders: Sequence[str | os.PathLike[str]],
                  outdir: str | os.PathLike[str], config: ClipConfig | None = None) -> list[dict[str, Any]]:
    """Cut the mini-clips of every CSV video found in ``video_folders`` (``<id>.mp4`` ...) into ``outdir``;
    returns one record per mini-clip (``written``, or ``dropped`` with the reason)."""
    cfg = config or ClipConfig()
    folders = [Path(f) for f in video_folders]
    records: list[dict[str, Any]] = []
    for video in read_charades_csv(csv_path):
        minis = split_windows(select_windows(video), cfg.clip_s)
        path = _find_video(video.video_id, folders) if minis else None
        if path is None:
            records += [{"type": "clip", "video_id": video.video_id, "start_s": m.start_s, "decision": "dropped",
                         "reason": "video file not found", "action_class": m.action_class} for m in minis]
            continue
        plans = [ClipPlan(video_id=video.video_id, shot=Shot(shot_id=m.window_id, start_frame=0, end_frame=2**62,
                                                            start_s=m.start_s, end_s=m.end_s, analysed_frames=0,
                                                            ended_by="end", max_drift=0.0, usable=True),
                          start_s=m.start_s, slot_times_s=tuple(m.start_s + j / cfg.fps
                                                                for j in range(cfg.frames_per_clip)))
                 for m in minis]
        assembler = ClipAssembler(plans)
        done = []
        for frame in open_video(path, max_side_px=cfg.max_side_px):
            done += assembler.update(frame.index, frame.time_s, frame.rgb)
        done += assembler.finish()
        for clip in done:
            files = write_clip(Path(outdir), clip, cfg)
            records.append({"type": "clip", "video_id": video.video_id, "clip_id": files.clip_id,
                            "start_s": clip.plan.start_s, "decision": "written", "reason": "charades window",
                            "keyframes": list(files.keyframes), "width": files.width, "height": files.height})
        records += [{"type": "clip", "video_id": video.video_id, "start_s": p.start_s, "decision": "dropped",
                     "reason": "the video ended before the clip's last frame"} for p in assembler.incomplete]
    return records

"""The real clip of the demo: 3 s of the RBO dataset's ``laptop01`` (CC-BY 4.0), and our annotation of it.

How it was chosen (before any model was run on it): of the four RBO videos among the shared real clips (the
only ones whose licence lets them ship), ``laptop01`` is the only one whose annotation has no unannotated
second moving part and whose part is moved by a hand (not a tool), and its whole motion (frames 91-143, the
lid shut by hand) fits in the official 3 s window. The window [:data:`FIRST_FRAME`, :data:`FIRST_FRAME` + 90)
is centred on that motion.

:func:`build_real_clip` made the shipped files from ``../shared/data`` (``video/rbo_laptop01.avi`` and
``realvideo_dev.json``, read with :mod:`arti3d.eval.realvideo`): the 90 frames re-encoded as H.264 at the
source's 30 fps and size, and the annotation re-indexed to the trimmed clip (frame ``i`` of the clip is frame
``FIRST_FRAME + i`` of the source) in the same realvideo format, so the same reader reads it. Rebuild with::

    python -c "from arti3d.demo.footage import *; build_real_clip('../shared/data', 'src/arti3d/demo/media')"

``media/ATTRIBUTION.md`` beside the files gives the credit the licence asks for.
"""

from __future__ import annotations

import json
import os
from fractions import Fraction
from pathlib import Path
from typing import Any

import av

from arti3d.errors import InputError
from arti3d.eval.realvideo import RealVideoClip, read_realvideo_clips
from arti3d.io.atomic import atomic_write, write_text_atomic

__all__ = ["ANNOTATION_NAME", "CLIP_NAME", "FIRST_FRAME", "MEDIA_DIR", "NUM_FRAMES", "SOURCE_NAME",
           "build_real_clip", "real_clip_annotation"]

#: Folder of the shipped clip, its annotation and its attribution.
MEDIA_DIR = Path(__file__).resolve().parent / "media"
#: The source video in ``../shared/data/video``, its first frame in the clip, and the clip's length.
SOURCE_NAME = "rbo_laptop01.avi"
FIRST_FRAME = 72
NUM_FRAMES = 90
CLIP_NAME = f"rbo_laptop01_f{FIRST_FRAME}-{FIRST_FRAME + NUM_FRAMES - 1}.mp4"
ANNOTATION_NAME = CLIP_NAME.replace(".mp4", ".json")


def _shift(window: tuple[int, int]) -> list[int]:
    return [max(0, window[0] - FIRST_FRAME), min(NUM_FRAMES - 1, window[1] - FIRST_FRAME)]


def real_clip_annotation(clip: RealVideoClip) -> dict[str, Any]:
    """The realvideo document of the trimmed clip: ``clip``'s annotated frames inside the window, re-indexed."""
    frames = []
    for f in clip.frames:
        i = f.index - FIRST_FRAME
        if not 0 <= i < NUM_FRAMES:
            continue
        record: dict[str, Any] = {"index": i, "positive": f.positive}
        if f.positive and f.box_xyxy_px is not None and f.axis_px is not None:
            record |= {"box": list(f.box_xyxy_px), "axis": list(f.axis_px), "axis_visible": True}
        frames.append(record)
    return {
        "version": 1, "coords": "original pixels",
        "note": (f"Frames {FIRST_FRAME}-{FIRST_FRAME + NUM_FRAMES - 1} of the RBO dataset's laptop01 (CC-BY 4.0, see "
                 f"ATTRIBUTION.md), re-indexed from 0; annotation derived from realvideo_dev.json."),
        "videos": [{
            "file": CLIP_NAME, "width": clip.width, "height": clip.height, "fps": 30.0, "frame_count": NUM_FRAMES,
            "motion_window": _shift(clip.motion_window), "keyframe_window": _shift(clip.keyframe_window),
            "type": clip.kind, "confidence": clip.confidence, "unannotated_motion": [],
            "note": "A hand shuts the laptop lid; hinge = the seam of lid and base (horizontal in the image).",
            "frames": frames,
        }],
    }


def build_real_clip(shared_data: str | os.PathLike[str], outdir: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write the trimmed clip and its annotation into ``outdir`` (see the module docstring); returns both paths.

    Raises:
        InputError: the shared video or annotation is missing or unreadable.
    """
    root = Path(shared_data)
    clips = {c.name: c for c in read_realvideo_clips(root / "realvideo_dev.json")}
    stem = Path(SOURCE_NAME).stem
    if stem not in clips:
        raise InputError(f"{root / 'realvideo_dev.json'}: no annotation of {SOURCE_NAME}")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    video = out / CLIP_NAME
    with av.open(str(root / "video" / SOURCE_NAME)) as src, atomic_write(video, suffix=".mp4") as tmp:
        stream = src.streams.video[0]
        with av.open(str(tmp), mode="w", format="mp4") as dst:
            enc = dst.add_stream("libx264", rate=30)
            enc.width, enc.height, enc.pix_fmt = stream.codec_context.width, stream.codec_context.height, "yuv420p"
            enc.time_base = Fraction(1, 30)
            enc.options = {"crf": "20", "preset": "slow"}
            for i, frame in enumerate(src.decode(stream)):
                if i >= FIRST_FRAME + NUM_FRAMES:
                    break
                if i >= FIRST_FRAME:
                    new = av.VideoFrame.from_ndarray(frame.to_ndarray(format="rgb24"), format="rgb24")
                    new.pts = i - FIRST_FRAME
                    dst.mux(enc.encode(new.reformat(format="yuv420p")))
            dst.mux(enc.encode(None))
    doc = real_clip_annotation(clips[stem])
    annotation = write_text_atomic(out / ANNOTATION_NAME, json.dumps(doc, indent=1) + "\n")
    return video, annotation

"""``analyze()``: decode -> detect -> person masks -> track and optimise -> export.

The main job of arti3d. It reads any source :func:`arti3d.io.video.open_video` accepts, runs the
per-frame detector, optionally segments people (their pixels are occluders for the temporal
optimisation), explains tracks with one 3D articulation each, and writes the requested files.

Resolution: frames are decoded at most ``RunConfig.max_side_px`` on their longer side (aspect kept) so
that absurd sizes neither exhaust memory nor slow the detector; everything is computed at that working
size and mapped back to the video's own pixels before it is returned or written (boxes, masks, axes and
the camera are scaled; 3D quantities do not change). Frames kept for the exports are stored as JPEG in
memory (about 100 KB each at 640x480).

Output folder: all files are first written into a temporary sibling folder which is renamed onto
``outdir`` only once every file is complete, so a crash never leaves partial output; an existing ``outdir``
is replaced only when it holds nothing but arti3d's own outputs (:mod:`arti3d.io.output_folder`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import cv2
import numpy as np
from numpy.typing import NDArray
from tqdm.auto import tqdm

from arti3d.articulate import ArticulationConfig, ArticulationOutput, articulate_video
from arti3d.articulate.flow_normal import FlowNormalConfig, flow_normal_detections
from arti3d.articulate.motion_tracks import MotionTrackConfig, covered
from arti3d.errors import Arti3dError, InputError
from arti3d.export import WRITERS, skip_reasons
from arti3d.export.overlay_video import overlay_size
from arti3d.flow import FlowConfig, VideoFlow
from arti3d.geometry.axis2d import rescale_line
from arti3d.geometry.boxes import fill_boxes
from arti3d.geometry.camera import Camera
from arti3d.geometry.masks import mask_to_rle, resize_mask, rle_to_mask
from arti3d.io.output_folder import check_output_folder, staged_output
from arti3d.io.video import open_video
from arti3d.motion_evidence import VideoScoreConfig, video_scores, with_video_scores
from arti3d.occluders import HandFinder, HandsOnFrames, PackedMasks, PersonSegmenter
from arti3d.results import Articulation, FrameDetection, VideoInfo, VideoResult
from arti3d.upright import SceneAxes, UprightConfig

if TYPE_CHECKING:  # torch is imported when a detector is first loaded, so that importing this module stays light
    from arti3d.detect import Detector

__all__ = ["ALL_FORMATS", "DEVICE_PATTERN", "METHODS", "PRECISIONS", "RunConfig", "StageTimes", "analyze",
           "auto_threads", "load_detector", "prepare_outdir", "usable_cores"]

logger = logging.getLogger(__name__)

ALL_FORMATS: tuple[str, ...] = tuple(WRITERS)

#: Accepted ``device`` values: ``cpu``, ``cuda`` (the current GPU) or ``cuda:N`` (GPU number N).
DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?")

#: Accepted ``RunConfig.method`` values.
METHODS: tuple[str, ...] = ("flow", "masks", "detector", "flow-normal")

#: Accepted ``RunConfig.precision`` values.
PRECISIONS: tuple[str, ...] = ("auto", "fp32")

#: Below this many analysed frames a second the flow method warns: its pairs then span 0.12 s or more of motion, and
#: a 10 fps real clip (a3d_teaser_microwave) analysed at stride 2, or written at 5 fps, lost its turning door (the
#: door's flow barely fits any candidate), where at 10 fps it is found (benchmarks/RESULTS.md, session 23).
LOW_ANALYSED_FPS = 8.0

#: Most torch threads the automatic rule picks (the lite model gains little beyond this; see benchmarks/RESULTS.md).
MAX_AUTO_THREADS = 8


def usable_cores() -> int:
    """CPU cores this process may use: its affinity mask, capped by a cgroup CPU quota (containers), >= 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text(encoding="ascii").split()[:2]
        if quota != "max" and float(period) > 0:
            cores = min(cores, math.ceil(float(quota) / float(period)))
    except (OSError, ValueError):
        pass
    return max(1, cores)


def auto_threads(workers: int = 1, cores: int | None = None) -> int:
    """Torch threads per process when the user sets none: half the usable cores shared by ``workers``
    processes, at least 1 and at most :data:`MAX_AUTO_THREADS`.

    Why half: torch's worker threads spin while they wait for each other, so a thread that has to share its core
    with another busy process (a second run, training, the video decoder, mediapipe) stalls every call. On the
    2-core development machine under load 1 thread was 4-7x faster than 2, and only ~20 % slower when idle
    (benchmarks/RESULTS.md); on 16 logical cores (8 physical) this gives torch's own choice, 8.
    """
    if workers < 1:
        raise ValueError(f"auto_threads: workers must be >= 1. Got {workers}")
    n = usable_cores() if cores is None else cores
    return max(1, min(MAX_AUTO_THREADS, n // (2 * workers)))


@dataclass(frozen=True, slots=True, kw_only=True)
class RunConfig:
    """Settings of one ``arti3d run``.

    Attributes:
        model: a shipped model name or a checkpoint path; None: the shipped default model
            (``arti3d.detect.DEFAULT_MODEL``).
        device: ``"cpu"``, ``"cuda"`` or ``"cuda:N"`` (see :data:`DEVICE_PATTERN`).
        stride: analyse every ``stride``-th frame.
        start: first frame index analysed.
        end: analyse frames with index < ``end`` (None: to the end).
        hfov_deg: horizontal field of view in degrees; None with no ``intrinsics``: the default camera.
        intrinsics: (fx, fy, cx, cy) in the video's own pixels; overrides ``hfov_deg``.
        image_fps: frame rate in frames per second of a folder of images (or one image), which has no clock of
            its own: timestamps ``index / image_fps`` and ``video.fps``; None: 30, the paper's clip rate. Ignored
            for videos.
        score_threshold: detections below this score are dropped before tracking: the run's one threshold,
            whatever the model's own ``DetectorConfig.score_threshold`` (lowered for the run when higher).
            None: the threshold the model's training calibrated it for (``Detector.run_score_threshold``,
            0.3 for lite-real-v2, whose static real parts were trained towards 0.3), else 0.5.
        person_mask: segment people and ignore their pixels in the optimisation.
        hand_every: ``method="flow"`` looks for hands (``arti3d.occluders.HandFinder``, 26-36 ms a frame on one core
            here) on every ``hand_every``-th analysed frame where a part it finds rotating moves, and reports a hinge
            far from the hands that move it (``FlowTrackConfig.hand_lever_min``); 0: no hands. Needs mediapipe (the
            ``person`` extra), like ``person_mask``; without it the run warns and goes on without hands.
        flip_rescue: ``method="flow"`` detects again, on the frame mirrored left-right (``arti3d.detect.mirror``),
            every analysed frame where a moving region (``arti3d.articulate.motion_tracks``) lies outside every kept
            detection, and tracks the mirrored view's detections above the threshold that hold such a region with
            the kept ones (``motion_tracks.motion_confirmed``): the detector's score of a moving part sits near the
            threshold on real footage and the mirrored view moves it (benchmarks/RESULTS.md, sessions 20-21). The
            frames are those kept for the exports (JPEG quality 92); the time counts as detection.
        formats: which files to write (keys of ``arti3d.export.WRITERS``).
        max_side_px: working resolution cap in pixels (longer side).
        batch_size: frames per detector call.
        precision: ``"auto"``: the detector runs under bf16 autocast where its model asks for it and the CPU runs
            bf16 natively (about 2x faster there), else fp32; ``"fp32"``: fp32 everywhere, so that a video gives
            the same result on every CPU (bf16 rounding moves detections a little, and the video results with
            them: benchmarks/RESULTS.md, session 15). A detector passed to :func:`analyze` keeps its own.
        threads: torch intra-op threads while detecting; None: :func:`auto_threads` (half the usable cores, 1 on
            2 cores, where 1 thread ran 4-7x faster than 2 under load; see benchmarks/RESULTS.md). The previous
            setting is restored afterwards.
        method: how the video's articulations are found. ``"flow"`` (default): tracks of detections explained by
            the optical flow of their pixels (``ArticulationConfig.method = "flow"``); ``"masks"``: the paper's
            optimisation of reprojected outlines against the detected masks (``ArticulationConfig.method =
            "masks"``). Either replaces ``articulation.method``. Two of the paper's baselines (Table 2), which
            find no articulation: ``"detector"``, the per-frame detector alone (its detections above the run's
            threshold, no tracking, no re-scoring); ``"flow-normal"``, the paper's Flow+Normal baseline
            (``arti3d.articulate.flow_normal``: boxes, axes and scores from the camera-compensated flow
            magnitude, normals from the overlapping detections), whose detections replace the detector's.
        flow: settings of the optical flow stage (used by ``method="flow"`` and ``"flow-normal"``).
        flow_normal: settings of the Flow+Normal baseline (used by ``method="flow-normal"``).
        upright: settings of the room's axes (``arti3d.upright``: the vanishing points of its vertical and
            horizontal edges), to which ``method="flow"`` snaps axes (``FlowTrackConfig.upright_snap_deg``).
        articulation: the temporal optimisation's settings.
        video_score: settings of each output detection's ``video_score`` (``arti3d.motion_evidence``: up where an
            accepted articulation explains the detection and the flow shows the part moving at that frame, down
            where it is static or unexplained), computed after the articulation stage by the methods that
            articulate ("flow", "masks"; the others leave it None) on the optical flow (built for it when the
            method built none); None: no video score. ``score`` stays the per-frame score of the paper's protocol.
    """

    model: str | None = None
    device: str = "cpu"
    stride: int = 1
    start: int = 0
    end: int | None = None
    hfov_deg: float | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    image_fps: float | None = None
    score_threshold: float | None = None
    person_mask: bool = True
    hand_every: int = 3
    flip_rescue: bool = True
    formats: tuple[str, ...] = ALL_FORMATS
    max_side_px: int = 1280
    batch_size: int = 4
    threads: int | None = None
    precision: Literal["auto", "fp32"] = "auto"
    method: Literal["flow", "masks", "detector", "flow-normal"] = "flow"
    flow: FlowConfig = field(default_factory=FlowConfig)
    flow_normal: FlowNormalConfig = field(default_factory=FlowNormalConfig)
    upright: UprightConfig = field(default_factory=UprightConfig)
    articulation: ArticulationConfig = field(default_factory=ArticulationConfig)
    video_score: VideoScoreConfig | None = field(default_factory=VideoScoreConfig)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"RunConfig.method must be one of {METHODS}. Got {self.method!r}")
        if not isinstance(self.device, str) or DEVICE_PATTERN.fullmatch(self.device) is None:
            raise ValueError(f"RunConfig.device must be 'cpu', 'cuda' or 'cuda:N'. Got {self.device!r}")
        if self.stride < 1:
            raise ValueError(f"RunConfig.stride must be >= 1. Got {self.stride}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"RunConfig.precision must be 'auto' or 'fp32'. Got {self.precision!r}")
        if self.hand_every < 0:
            raise ValueError(f"RunConfig.hand_every must be >= 0 (0: no hands). Got {self.hand_every}")
        if self.start < 0 or (self.end is not None and self.end <= self.start):
            raise ValueError(f"RunConfig.start/end must satisfy 0 <= start < end. Got {self.start}, {self.end}")
        if self.intrinsics is not None and (len(self.intrinsics) != 4
                                            or not all(math.isfinite(float(v)) for v in self.intrinsics)
                                            or not (self.intrinsics[0] > 0 and self.intrinsics[1] > 0)):
            raise ValueError(f"RunConfig.intrinsics must be four finite numbers (fx, fy, cx, cy) with fx, fy > 0 "
                             f"px. Got {self.intrinsics}")
        if self.image_fps is not None and not (math.isfinite(self.image_fps) and 0 < self.image_fps <= 1000):
            raise ValueError(f"RunConfig.image_fps must be in (0, 1000] frames per second. Got {self.image_fps}")
        if self.hfov_deg is not None and not 0 < self.hfov_deg < 180:
            raise ValueError(f"RunConfig.hfov_deg must be in (0, 180) degrees. Got {self.hfov_deg}")
        if self.score_threshold is not None and not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f"RunConfig.score_threshold must be in [0, 1]. Got {self.score_threshold}")
        unknown = [f for f in self.formats if f not in WRITERS]
        if unknown:
            raise ValueError(f"RunConfig.formats: unknown {unknown}; valid: {sorted(WRITERS)}")
        if self.max_side_px < 64:
            raise ValueError(f"RunConfig.max_side_px must be >= 64. Got {self.max_side_px}")
        if self.batch_size < 1:
            raise ValueError(f"RunConfig.batch_size must be >= 1. Got {self.batch_size}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"RunConfig.threads must be >= 1. Got {self.threads}")

    def camera_for(self, width: int, height: int) -> Camera:
        """The camera of a ``width`` x ``height`` video under these settings."""
        if self.intrinsics is not None:
            fx, fy, cx, cy = self.intrinsics
            return Camera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height)
        if self.hfov_deg is not None:
            return Camera.from_fov(width, height, self.hfov_deg)
        return Camera.default(width, height)


@dataclass(slots=True)
class StageTimes:
    """Wall-clock seconds spent in each stage of one run, and ``flip_frames``: the analysed frames detected a second
    time mirrored (``RunConfig.flip_rescue``; their seconds are in ``detect_s``)."""

    decode_s: float = 0.0
    detect_s: float = 0.0
    person_s: float = 0.0
    flow_s: float = 0.0
    articulate_s: float = 0.0
    export_s: float = 0.0
    flip_frames: int = 0

    def as_dict(self) -> dict[str, float]:
        """{stage: seconds}; ``articulate_s`` excludes the optical flow it asked for (``flow_s``)."""
        return {k: getattr(self, k) for k in ("decode_s", "detect_s", "person_s", "flow_s", "articulate_s",
                                              "export_s")}


# --------------------------------------------------------------------------------------------- output folder
def prepare_outdir(outdir: str | Path, overwrite: bool, inputs: Sequence[str | Path] = ()) -> Path:
    """Check that ``outdir`` can receive the results before any work is done; returns it absolute.

    Only a folder that is new, empty or holds nothing but arti3d's own outputs (see
    :mod:`arti3d.io.output_folder`) is accepted; ``overwrite`` is needed to replace those outputs.
    Temporary folders left by killed runs into the same folder are removed.

    Raises:
        InputError: ``outdir`` is a file, holds one of ``inputs``, is not empty without ``overwrite``,
            holds files arti3d did not write, or is not writable.
    """
    return check_output_folder(outdir, overwrite=overwrite, inputs=inputs)


# --------------------------------------------------------------------------------------------- scaling
def _scale_detection(det: FrameDetection, sx: float, sy: float, width: int, height: int) -> FrameDetection:
    x1, y1, x2, y2 = det.box_xyxy_px
    box = (min(x1 * sx, width), min(y1 * sy, height), min(x2 * sx, width), min(y2 * sy, height))
    mask = None
    if det.mask is not None:
        mask = mask_to_rle(resize_mask(rle_to_mask(det.mask), width, height))
    # the working frame's pixels are the video's divided by (sx, sy): x_work = x_video / sx
    rot = det.rotation_axis
    if rot is not None:
        rot = rescale_line(rot[0], rot[1], rot[2], 1.0 / sx, 1.0 / sy)
    tra = det.translation_axis
    if tra is not None:
        tra = rescale_line(tra[0], tra[1], 0.0, 1.0 / sx, 1.0 / sy)[:2]
    return replace(det, box_xyxy_px=box, mask=mask, rotation_axis=rot, translation_axis=tra)


def _scale_articulation(art: Articulation, sx: float, sy: float) -> Articulation:
    """The articulation's pixel fields (axis lines, part boxes, part outline) in the video's own pixels."""
    def xyxy(a: tuple[float, float, float, float] | None) -> tuple[float, float, float, float] | None:
        return None if a is None else (a[0] * sx, a[1] * sy, a[2] * sx, a[3] * sy)

    boxes = None if art.part_boxes_px is None else tuple(xyxy(b) for b in art.part_boxes_px)
    outline = None if art.part_outline_px is None else tuple((u * sx, v * sy) for u, v in art.part_outline_px)
    return replace(art, axis_lines_px=tuple(xyxy(a) for a in art.axis_lines_px), part_boxes_px=boxes,
                   part_outline_px=outline)


# --------------------------------------------------------------------------------------------- frames
class _JpegFrames:
    """The analysed frames, kept as JPEG in memory; ``frame(i)`` decodes position i at a given size."""

    def __init__(self, quality: int = 92) -> None:
        self._jpegs: list[bytes] = []
        self._quality = quality

    def add(self, rgb: NDArray[np.uint8]) -> None:
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, self._quality])
        if not ok:
            raise Arti3dError("could not encode a frame for the exports")
        self._jpegs.append(buf.tobytes())

    def __len__(self) -> int:
        return len(self._jpegs)

    def provider(self, width: int, height: int) -> Callable[[int], NDArray[np.uint8]]:
        """A FrameProvider giving RGB frames at ``width`` x ``height``."""

        def frame(i: int) -> NDArray[np.uint8]:
            bgr = cast("NDArray[np.uint8]", cv2.imdecode(np.frombuffer(self._jpegs[i], np.uint8), cv2.IMREAD_COLOR))
            rgb = cast("NDArray[np.uint8]", cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            if rgb.shape[1] != width or rgb.shape[0] != height:
                rgb = cast("NDArray[np.uint8]", cv2.resize(rgb, (width, height), interpolation=cv2.INTER_LINEAR))
            return rgb

        return frame


def _optional(build: Callable[[], Any], what: str) -> Any:
    """``build()`` (a mediapipe tool of ``arti3d.occluders``), or None with a warning where mediapipe is missing."""
    try:
        return build()
    except ImportError as exc:
        logger.warning("%s skipped: %s", what, exc)
        return None


@contextlib.contextmanager
def _torch_threads(threads: int | None) -> Iterator[None]:
    import torch

    if threads is None:
        threads = auto_threads()
        logger.info("torch threads: %d (automatic: %d usable cores)", threads, usable_cores())
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _warn_if_sparse(source: object, stamps: Sequence[float], cfg: RunConfig) -> None:
    """Log a warning when the flow method analyses fewer than ``LOW_ANALYSED_FPS`` frames a second."""
    if cfg.method not in ("flow", "flow-normal") or len(stamps) < 2 or stamps[-1] <= stamps[0]:
        return
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    if rate < LOW_ANALYSED_FPS:
        logger.warning("%s: %.1f frames a second are analysed (stride %d); below %g the flow fit often loses a turning "
                       "part (benchmarks/RESULTS.md); use --stride 1 or footage of a higher frame rate",
                       source, rate, cfg.stride, LOW_ANALYSED_FPS)


def load_detector(model: str | None, device: str = "cpu", precision: str = "auto") -> Detector:
    """:meth:`Detector.load` (``model`` None: the shipped default model; ``precision`` as
    :attr:`RunConfig.precision`), with any malformed weights file reported as one :class:`InputError`.

    ``Detector.load`` checks the file's format tag; a file that carries the tag but not the layout (no
    ``config``, a state dict that is not a mapping of tensors...) would otherwise fail deep inside.
    """
    from arti3d.detect import DEFAULT_MODEL, Detector

    _check_device(device)
    model = DEFAULT_MODEL if model is None else model
    try:
        return Detector.load(model, device=device, fp32=precision == "fp32")
    except (KeyError, AttributeError, TypeError, ValueError, IndexError) as exc:
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise InputError(f"{model}: not a valid arti3d detector file ({reason})") from None


def _check_device(device: str) -> None:
    if device == "cpu":
        return
    if DEVICE_PATTERN.fullmatch(device) is None:
        raise InputError(f"--device must be cpu, cuda or cuda:N. Got {device!r}")
    import torch

    if not torch.cuda.is_available():
        raise InputError(f"--device {device}: CUDA is not available on this machine (use --device cpu)")
    number = int(device.partition(":")[2] or 0)
    if number >= torch.cuda.device_count():
        raise InputError(f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s) "
                         f"(cuda:0 to cuda:{torch.cuda.device_count() - 1})")


# --------------------------------------------------------------------------------------------- main job
def analyze(source: str | Path, outdir: str | Path | None = None, config: RunConfig | None = None, *,
            overwrite: bool = False, progress: bool = True, detector: Detector | None = None,
            times: StageTimes | None = None, source_name: str | None = None,
            segmenter: Callable[[NDArray[np.uint8]], NDArray[np.bool_] | None] | None = None,
            hand_finder: Callable[[NDArray[np.uint8]], NDArray[np.float64]] | None = None,
            flip_detector: Detector | None = None) -> VideoResult:
    """Find and describe the articulations in a video, a folder of images or one image.

    Args:
        source: the input (any format :func:`arti3d.io.video.open_video` accepts).
        outdir: folder for the files of ``config.formats``; None writes nothing.
        config: settings (default :class:`RunConfig()`).
        overwrite: replace a non-empty ``outdir``.
        progress: show tqdm progress bars.
        detector: an already loaded detector (else ``config.model`` is loaded).
        times: filled with the seconds spent per stage.
        source_name: what ``video.source`` says (default: ``source`` as given), e.g. where a temporary input
            is kept afterwards.
        segmenter: an already built person segmenter (RGB uint8 (H, W, 3) at the working size -> bool (H, W)
            mask or None), called once per analysed frame in frame order, used whatever ``config.person_mask``
            says (else one is built when ``config.person_mask``), e.g. to replay cached masks.
        hand_finder: an already built hand finder (RGB uint8 at the working size -> (N, 2) hand centres, working
            pixels; else one is built when ``config.hand_every`` is not 0), called by the flow method on every
            ``config.hand_every``-th analysed frame where a rotating part moves (``arti3d.occluders.HandsOnFrames``).
        flip_detector: what ``config.flip_rescue`` runs on the mirrored frames (default: ``detector``, or the
            loaded one), e.g. to replay cached detections of the mirrored video.

    Returns:
        The :class:`VideoResult`, in the video's own pixels.

    Raises:
        Arti3dError: bad input, model or output folder (one line naming the file and the problem).
    """
    cfg = config or RunConfig()
    st = times if times is not None else StageTimes()
    out = prepare_outdir(outdir, overwrite, inputs=[source]) if outdir is not None else None
    _check_device(cfg.device)
    t0 = time.perf_counter()
    reader = open_video(source, stride=cfg.stride, start=cfg.start, end=cfg.end, max_side_px=cfg.max_side_px,
                        image_fps=cfg.image_fps)
    info = reader.info
    st.decode_s += time.perf_counter() - t0
    if out is not None and "overlay" in cfg.formats:
        overlay_size(info.native_width, info.native_height)  # fails now, not after the analysis
    det = detector if detector is not None else load_detector(cfg.model, cfg.device, cfg.precision)
    if segmenter is None and cfg.person_mask:
        segmenter = _optional(PersonSegmenter, "person masks")
    work_cam = cfg.camera_for(info.native_width, info.native_height).scaled(info.width, info.height)
    # The run's score threshold is applied once, below; an arti3d Detector whose own threshold is higher (the
    # official preset's 0.7) is told to keep what the run asks for.
    threshold = cfg.score_threshold if cfg.score_threshold is not None else (
        getattr(det, "run_score_threshold", None) or 0.5)
    cfg = dataclasses.replace(cfg, score_threshold=threshold)  # result.json records the value used
    keep_scores = getattr(det, "keeping_scores_from", None)
    with _torch_threads(cfg.threads), keep_scores(threshold) if keep_scores else contextlib.nullcontext():
        detections, occluders, indices, stamps, store = _detect_frames(reader, det, segmenter, cfg, st, progress,
                                                                       work_cam)
    if not indices:
        raise InputError(f"{source}: no frame in the selected range (start {cfg.start}, end {cfg.end})")
    _warn_if_sparse(source, stamps, cfg)
    t0 = time.perf_counter()
    kept = [[d for d in frame if d.score >= threshold] for frame in detections]
    flow = None
    if cfg.method in ("flow", "flow-normal"):  # the bottom-up baseline keeps only people out of the homography
        flow = VideoFlow(store.provider(info.width, info.height), stamps, cfg.flow, exclude=_moving_things(
            kept if cfg.method == "flow" else [[] for _ in kept], occluders, info.width, info.height))
    if cfg.method in ("detector", "flow-normal"):
        output = _baseline_output(cfg, kept, flow, indices, occluders, info.width, info.height)
    else:
        art_cfg = dataclasses.replace(cfg.articulation, method="flow" if cfg.method == "flow" else "masks")
        frames = store.provider(info.width, info.height)
        axes_at = None if flow is None or not cfg.upright.enabled else SceneAxes(frames, len(indices), work_cam,
                                                                                 cfg.upright)
        hands = built = None
        if cfg.hand_every > 0 and flow is not None:
            finder = hand_finder if hand_finder is not None else (built := _optional(HandFinder, "hands"))
            hands = None if finder is None else HandsOnFrames(frames, finder, cfg.hand_every)
        rescue = None
        if cfg.flip_rescue and flow is not None:
            rescue = _FlipRescue(frames, kept, indices, flip_detector if flip_detector is not None else det,
                                 work_cam, threshold, cfg, art_cfg.motion_tracks)
        try:
            output = articulate_video(kept, work_cam, art_cfg, occluders=occluders, timestamps_s=stamps, flow=flow,
                                      axes_at=axes_at, hands_at=hands, candidates_for=rescue)
        finally:
            if built is not None:
                built.close()
        if hands is not None:  # hands are looked for while tracks are fitted: their time is the people's
            st.person_s += hands.seconds
            st.articulate_s -= hands.seconds
        if rescue is not None:  # the second look is detection
            st.detect_s += rescue.seconds
            st.articulate_s -= rescue.seconds
            st.flip_frames += rescue.frames
    if flow is not None:
        st.flow_s += flow.stats.seconds
        st.articulate_s -= flow.stats.seconds
    if cfg.video_score is not None and cfg.method in ("flow", "masks"):  # the baselines articulate nothing
        scoring = flow if flow is not None else VideoFlow(
            store.provider(info.width, info.height), stamps, cfg.flow,
            exclude=_moving_things(kept, occluders, info.width, info.height))
        before = scoring.stats.seconds
        scores = video_scores(output.tracked or kept, output.tracks, output.articulations, scoring, cfg.video_score,
                              occluders)
        output = dataclasses.replace(output, detections=with_video_scores(output.detections, scores))
        st.flow_s += scoring.stats.seconds - before
        st.articulate_s -= scoring.stats.seconds - before
    st.articulate_s += time.perf_counter() - t0
    result = _video_result(source if source_name is None else source_name, info, cfg, indices, stamps, output)
    if out is not None:
        t0 = time.perf_counter()
        _write_outputs(result, out, store, cfg.formats, progress)
        st.export_s += time.perf_counter() - t0
    return result


class _FlipRescue:
    """``articulate_video(candidates_for)`` of ``RunConfig.flip_rescue``: the detector's answers, above the run's
    threshold, on the mirrored analysed frames where a moving region lies outside every kept detection."""

    def __init__(self, frames: Callable[[int], NDArray[np.uint8]], kept: Sequence[Sequence[FrameDetection]],
                 indices: Sequence[int], detector: Any, camera: Camera, threshold: float, cfg: RunConfig,
                 motion: MotionTrackConfig) -> None:
        self._frames, self._kept, self._indices, self._det = frames, kept, indices, detector
        self._camera, self._threshold, self._cfg, self._motion = camera, threshold, cfg, motion
        #: seconds spent decoding and detecting the mirrored frames; frames looked at again.
        self.seconds = 0.0
        self.frames = 0

    def __call__(self, records: Sequence[Sequence[FrameDetection]]) -> list[list[FrameDetection]]:
        from arti3d.detect.mirror import detect_mirrored  # arti3d.detect imports torch: not at the CLI's start

        t0 = time.perf_counter()
        out: list[list[FrameDetection]] = [[] for _ in records]
        need = [p for p, regions in enumerate(records)
                if any(not covered(r.box_xyxy_px, [d.box_xyxy_px for d in self._kept[p]], self._motion)
                       for r in regions)]
        keep = getattr(self._det, "keeping_scores_from", None)
        with _torch_threads(self._cfg.threads), keep(self._threshold) if keep else contextlib.nullcontext():
            for k in range(0, len(need), self._cfg.batch_size):
                chunk = need[k:k + self._cfg.batch_size]
                found = detect_mirrored(self._det, [self._frames(p) for p in chunk],
                                        [int(self._indices[p]) for p in chunk], self._camera)
                for p, frame in zip(chunk, found, strict=True):
                    out[p] = [d for d in frame if d.score >= self._threshold]
        self.frames = len(need)
        self.seconds += time.perf_counter() - t0
        logger.debug("flip rescue: %d of %d analysed frames looked at mirrored, %d detections above %.2f",
                     len(need), len(records), sum(map(len, out)), self._threshold)
        return out


def _baseline_output(cfg: RunConfig, kept: list[list[FrameDetection]], flow: VideoFlow | None,
                     indices: Sequence[int], occluders: Sequence[NDArray[np.bool_] | None] | None, width: int,
                     height: int) -> ArticulationOutput:
    """The detections of the paper's baselines (no tracks, no articulations): ``"detector"``, the kept detections
    as the detector gave them; ``"flow-normal"``, :func:`arti3d.articulate.flow_normal.flow_normal_detections`."""
    if cfg.method == "flow-normal" and flow is not None:
        kept = flow_normal_detections(flow, indices, width, height, kept, occluders, cfg.flow_normal)
    return ArticulationOutput(tracks=(), articulations=(), detections=tuple(tuple(f) for f in kept))


def _moving_things(detections: Sequence[Sequence[FrameDetection]], occluders: Sequence[NDArray[np.bool_] | None] | None,
                   width: int, height: int) -> Callable[[int], NDArray[np.bool_]]:
    """Per analysed frame, the pixels that may move on their own (detected boxes grown by 10 %, people): kept out
    of the camera homography of the flow stage."""

    def exclude(i: int) -> NDArray[np.bool_]:
        people = None if occluders is None else occluders[i]
        mask = np.zeros((height, width), dtype=bool) if people is None else np.array(people, dtype=bool)
        grown = []
        for det in detections[i]:
            x1, y1, x2, y2 = det.box_xyxy_px
            px, py = 0.1 * (x2 - x1), 0.1 * (y2 - y1)
            grown.append((x1 - px, y1 - py, x2 + px, y2 + py))
        return fill_boxes(mask, grown)

    return exclude


def _detect_frames(reader: Any, det: Detector, segmenter: Any, cfg: RunConfig, st: StageTimes, progress: bool,
                   camera: Camera) -> tuple[list[list[FrameDetection]], PackedMasks | None, list[int],
                              list[float], _JpegFrames]:
    detections: list[list[FrameDetection]] = []
    occluders = PackedMasks() if segmenter is not None else None  # a dense mask per frame would be 8x larger
    indices: list[int] = []
    stamps: list[float] = []
    store = _JpegFrames()
    batch: list[NDArray[np.uint8]] = []
    batch_idx: list[int] = []

    def flush() -> None:
        t = time.perf_counter()
        detections.extend(det(batch, frame_indices=batch_idx, camera=camera))
        st.detect_s += time.perf_counter() - t
        if segmenter is not None and occluders is not None:
            t = time.perf_counter()
            for frame in batch:
                occluders.append(segmenter(frame))
            st.person_s += time.perf_counter() - t
        batch.clear()
        batch_idx.clear()

    bar = tqdm(total=reader.selected_count_estimate, desc="detect", unit="frame", disable=not progress)
    it = iter(reader)
    while True:
        t = time.perf_counter()
        frame = next(it, None)
        st.decode_s += time.perf_counter() - t
        if frame is None:
            break
        indices.append(frame.index)
        stamps.append(frame.time_s)
        store.add(frame.rgb)
        batch.append(frame.rgb)
        batch_idx.append(frame.index)
        if len(batch) == cfg.batch_size:
            flush()
        bar.update(1)
    if batch:
        flush()
    bar.close()
    return detections, occluders, indices, stamps, store


def _video_result(source: str | Path, info: Any, cfg: RunConfig, indices: Sequence[int], stamps: Sequence[float],
                  output: Any) -> VideoResult:
    sx = info.native_width / info.width
    sy = info.native_height / info.height
    w, h = info.native_width, info.native_height
    dets = output.detections
    arts = output.articulations
    if (w, h) != (info.width, info.height):
        dets = [[_scale_detection(d, sx, sy, w, h) for d in frame] for frame in dets]
        arts = [_scale_articulation(a, sx, sy) for a in arts]
    from arti3d.detect import DEFAULT_MODEL

    config = asdict(cfg)
    config["formats"] = list(cfg.formats)
    config["model"] = DEFAULT_MODEL if cfg.model is None else cfg.model
    return VideoResult(
        video=VideoInfo(source=str(source), width=w, height=h, fps=float(info.fps),
                        frame_indices=tuple(indices), timestamps_s=tuple(float(t) for t in stamps)),
        camera=cfg.camera_for(w, h), detections=tuple(tuple(f) for f in dets),
        tracks=tuple(output.tracks), articulations=tuple(arts), config=_jsonable(config))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    return str(value)


def _write_outputs(result: VideoResult, out: Path, store: _JpegFrames, formats: Sequence[str], progress: bool) -> None:
    skipped = skip_reasons(result, formats)
    for reason in dict.fromkeys(skipped.values()):  # one line per reason: "glb, urdf skipped: ..."
        names = [name for name, why in skipped.items() if why == reason]
        logger.info("%s skipped: %s", ", ".join(names), reason)
    with staged_output(out) as tmp:
        provider = store.provider(result.video.width, result.video.height)
        for name in tqdm([f for f in formats if f not in skipped], desc="export", unit="file", disable=not progress):
            WRITERS[name](result, tmp, provider)

"""Data mining: from a pile of videos to clips worth annotating (paper §3 and its supplement).

``run_mining`` (shots -> hand filter -> clips -> optional category filter -> manifest), ``import_annotations``
(mosaic annotations -> official ``cached_set_<split>.json``) and ``mine_charades`` (Charades mini-clips).
"""

from arti3d.mine.annotations import ImportConfig, import_annotations
from arti3d.mine.charades import mine_charades
from arti3d.mine.runner import MineConfig, MiningSummary, VideoSummary, mine_video, run_mining

__all__ = ["ImportConfig", "MineConfig", "MiningSummary", "VideoSummary", "import_annotations", "mine_charades",
           "mine_video", "run_mining"]

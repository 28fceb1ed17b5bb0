"""Batch runs of ``arti3d run``: many videos, one output folder each, a summary table, resumable, on local
processes or a dask cluster (see :mod:`arti3d.batch.runner`)."""

from arti3d.batch.inputs import BatchItem, expand_inputs, is_batch
from arti3d.batch.runner import BatchSummary, analyse_video, run_batch
from arti3d.batch.summary import CSV_COLUMNS, SUMMARY_CSV, SUMMARY_JSONL, VideoRow

__all__ = ["CSV_COLUMNS", "SUMMARY_CSV", "SUMMARY_JSONL", "BatchItem", "BatchSummary", "VideoRow", "analyse_video",
           "expand_inputs", "is_batch", "run_batch"]

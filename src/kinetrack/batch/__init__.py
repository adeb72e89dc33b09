"""Batch runs: the pipeline over many videos on ``dask.distributed`` (a local cluster by
default, or an existing scheduler), with resume and per-video isolation."""

from kinetrack.batch._batch import BatchResult, VideoOutcome, is_complete, run_batch

__all__ = ["BatchResult", "VideoOutcome", "is_complete", "run_batch"]

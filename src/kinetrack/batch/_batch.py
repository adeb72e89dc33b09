"""Many videos at once: one pipeline run per video as a task on ``dask.distributed``."""

from __future__ import annotations

import csv
import glob
import io
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from kinetrack._files import atomic_path
from kinetrack.pipeline import ExecutionConfig, Pipeline, PipelineConfig, remove_stale_temporaries
from kinetrack.report import run_sinks

__all__ = ["BatchResult", "VideoOutcome", "is_complete", "run_batch"]



@dataclass(frozen=True, kw_only=True)
class VideoOutcome:
    """One video of a batch.

    Attributes
    ----------
    source : str
    out_dir : str
    status : {"done", "skipped", "failed"}
        ``skipped``: its outputs were already complete (a rerun).
    error : str or None
    stage : str or None
        The stage that failed (``run.json``'s ``failed_stage``: ``"read"``, ``"detection"``,
        ``"tracking"``, ``"mapping"``, ``"outputs"``, ``"finish: ..."``), for a failed video.
    frames, declarations : int
        Frames processed and objects declared, a failed video's up to its failure.
    seconds : float
        Wall time of its run (0 when skipped).
    ok : bool
        Whether the video is done (run now or before): ``status != "failed"``.
    reason : str
        Why not ``ok``: the stage and the error ("" when it is).
    """

    source: str
    out_dir: str
    status: str
    error: str | None = None
    stage: str | None = None
    frames: int = 0
    declarations: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status != "failed"

    @property
    def reason(self) -> str:
        if self.ok:
            return ""
        return f"{self.stage or 'run'}: {self.error or 'failed'}"


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """Attributes
    ----------
    outcomes : list of VideoOutcome
        In the order of the sources.
    summary : Path
        ``batch.json`` (``batch.csv`` beside it).
    """

    outcomes: list[VideoOutcome]
    summary: Path

    @property
    def failed(self) -> list[VideoOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]


def is_complete(out_dir: str | os.PathLike[str]) -> bool:
    """Whether ``out_dir`` holds a finished run: a ``run.json`` that says complete, and every
    file it lists present."""
    path = Path(out_dir) / "run.json"
    try:
        run = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    if not run.get("complete"):
        return False
    return all((Path(out_dir) / name).is_file() for name in run.get("files", {}).values())


def _expand(sources: str | Sequence[str | os.PathLike[str]]) -> list[str]:
    if isinstance(sources, (str, os.PathLike)):
        pattern = os.fspath(sources)
        matches = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        if not matches:
            raise FileNotFoundError(f"no files match {pattern!r}")
        return matches
    out = [os.fspath(s) for s in sources]
    if not out:
        raise ValueError("sources must name at least one video")
    return out


def _folders(sources: list[str]) -> list[str]:
    """A folder name per source: its stem; where stems repeat (``bear/video.mp4``,
    ``boat/video.mp4``), the parent folder's name and the stem; made unique by a suffix when
    those repeat too."""
    paths = [Path(source.rstrip("/")) for source in sources]
    stems = [p.stem or "video" for p in paths]
    repeated = {stem for stem in stems if stems.count(stem) > 1}
    names: list[str] = []
    seen: dict[str, int] = {}
    for path, stem in zip(paths, stems):
        name = f"{path.parent.name}-{stem}" if stem in repeated and path.parent.name else stem
        count = seen.get(name, 0)
        seen[name] = count + 1
        names.append(name if count == 0 else f"{name}-{count + 1}")
    return names


def _process(source: str, out_dir: str, config: PipelineConfig) -> VideoOutcome:
    """One task: run the pipeline, and turn any failure into an outcome (isolation)."""
    started = time.perf_counter()
    if config.execution.threads is None:  # a video per core: a second thread each would only contend
        config = replace(config, execution=ExecutionConfig(threads=1))
    try:
        result = Pipeline(config).run(source, out_dir, progress=False, sinks=run_sinks(config))
    except Exception as error:
        # the run wrote what it computed and a run.json saying how far it got, and where it failed
        try:
            run = json.loads((Path(out_dir) / "run.json").read_text())
        except (OSError, ValueError):
            run = {}
        return VideoOutcome(
            source=source, out_dir=out_dir, status="failed", error=f"{type(error).__name__}: {error}", stage=run.get("failed_stage"),
            frames=int(run.get("frames", 0)), declarations=int(run.get("declarations", 0)), seconds=time.perf_counter() - started,
        )
    return VideoOutcome(source=source, out_dir=out_dir, status="done", frames=result.frames, declarations=len(result.events), seconds=time.perf_counter() - started)


def _write_summary(out: Path, outcomes: dict[int, VideoOutcome], total: int) -> Path:
    rows = [asdict(outcomes[i]) for i in sorted(outcomes)]
    with atomic_path(out / "batch.json") as tmp:
        tmp.write_text(json.dumps({"videos": total, "finished": len(rows), "failed": sum(r["status"] == "failed" for r in rows), "outcomes": rows}, indent=2))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=[f for f in VideoOutcome.__dataclass_fields__])
    writer.writeheader()
    writer.writerows(rows)
    with atomic_path(out / "batch.csv") as tmp:
        tmp.write_text(text.getvalue())
    return out / "batch.json"


def run_batch(
    sources: str | Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    config: PipelineConfig | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> BatchResult:
    """Run the pipeline on every video, one ``dask.distributed`` task each.

    Parameters
    ----------
    sources : str or sequence
        A glob pattern (``"videos/*.mp4"``) or a list of sources (files or frame folders).
    out_dir : path-like
        Each video's files go to ``out_dir/<stem>/``; ``batch.json`` and ``batch.csv``
        summarise, rewritten as each video finishes.
    config : PipelineConfig, optional
    workers : int, optional
        Processes of the ``LocalCluster`` started when no scheduler is given (default: the
        CPU count, one thread each).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``) to use instead.
    progress : callable, optional
        Receives ``(videos finished, total)``.

    Returns
    -------
    BatchResult
        A video whose outputs are already complete is skipped (resume); a video that fails is
        recorded with its error while the others finish (isolation); a killed batch leaves no
        partial file under a real name, and a rerun redoes only unfinished videos.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError("kinetrack batch needs dask.distributed: pip install 'kinetrack[distributed]'") from None
    if workers is not None and scheduler is not None:
        raise ValueError("give workers (a local cluster) or scheduler (an existing one), not both")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be a positive int; got {workers!r}")
    config = PipelineConfig() if config is None else config
    paths = _expand(sources)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    folders = [str(out / name) for name in _folders(paths)]
    outcomes: dict[int, VideoOutcome] = {}
    pending = []
    for i, (source, folder) in enumerate(zip(paths, folders)):
        if is_complete(folder):
            outcomes[i] = VideoOutcome(source=source, out_dir=folder, status="skipped")
        else:
            remove_stale_temporaries(Path(folder))
            pending.append(i)
    if progress is not None:
        progress(len(outcomes), len(paths))
    if pending:
        if scheduler is not None:
            cluster, client = None, Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        try:
            futures = {client.submit(_process, paths[i], folders[i], config, key=f"kinetrack-{i}-{Path(paths[i]).name}", pure=False): i for i in pending}
            for future in as_completed(futures):
                i = futures[future]
                try:
                    outcomes[i] = future.result()
                except Exception as error:
                    outcomes[i] = VideoOutcome(source=paths[i], out_dir=folders[i], status="failed", error=f"{type(error).__name__}: {error}")
                _write_summary(out, outcomes, len(paths))
                if progress is not None:
                    progress(len(outcomes), len(paths))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    summary = _write_summary(out, outcomes, len(paths))
    return BatchResult(outcomes=[outcomes[i] for i in range(len(paths))], summary=summary)

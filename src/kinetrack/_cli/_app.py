"""Commands of the ``kinetrack`` tool."""

from __future__ import annotations

import dataclasses
import functools
import os
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

import kinetrack
from kinetrack import flow, geometry, synth
from kinetrack._progress import Progress, progress_bar
from kinetrack.datasets import read_laser_scans, read_mot, write_flo, write_mot
from kinetrack.detection import DetectorConfig, threshold_for_false_alarm_rate
from kinetrack.evaluation import mot_metrics
from kinetrack.pipeline import (
    EventsSink,
    MapConfig,
    OutputConfig,
    Pipeline,
    PipelineConfig,
    RunResult,
    config_to_toml,
    resolve_config,
    stabilize,
)
from kinetrack.report import OverlaySink, StatisticsPlotSink, contact_sheet, plot_map, run_sinks
from kinetrack.tracking import TrackerConfig, track_records
from kinetrack.video import open_video, read_image, write_image

app = typer.Typer(
    name="kinetrack",
    help="See what moves in video: flow, camera motion, minimum-delay detection, tracking, maps.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

_F = TypeVar("_F", bound=Callable[..., Any])
# Failures a user can fix: they get one line, not a traceback (unless --debug).
_USER_ERRORS = (ValueError, TypeError, OSError, ImportError)


class _State:
    debug = False
    quiet = False


_state = _State()


def _console(stderr: bool = False) -> Console:
    """A console that prints text as given: paths, sources and reasons can hold brackets
    ("clips/[2024]/", "frame[001].png") that rich markup would take for tags (and drop, or
    fail on); the few styled lines ask for ``markup=True`` and escape what they show."""
    return Console(stderr=stderr, highlight=False, soft_wrap=True, markup=False)


def _message(error: BaseException) -> str:
    """One line for a user error: an OSError names its file (``strerror: filename``), and the
    notes added on the way (a run's: where it stopped, where its files are) follow."""
    if isinstance(error, OSError) and error.strerror and error.filename:
        text = f"{error.strerror}: {error.filename}"
    else:
        text = str(error)
    return "; ".join(part.strip().replace("\n", " ") for part in (text, *getattr(error, "__notes__", ())) if part.strip())


def _friendly_errors(command: _F) -> _F:
    """Turn a user error into ``error: message`` on stderr and exit status 1, and Ctrl-C into
    one line and status 130 (the commands that write a run keep what was computed)."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except _USER_ERRORS as error:
            if _state.debug:
                raise
            # the message is text, not markup: "kinetrack[distributed]" keeps its brackets
            _console(stderr=True).print(f"[red]error:[/red] {escape(_message(error))}", markup=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt as interrupt:
            if _state.debug:
                raise
            notes = "; ".join(getattr(interrupt, "__notes__", ()))
            _console(stderr=True).print(f"interrupted {notes}".strip(), markup=False)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]


@contextmanager
def _progress(description: str, total: int | None) -> Iterator[Progress]:
    """A rich progress bar with frames/s and ETA, silent with --quiet."""
    if _state.quiet:
        yield lambda done, total: None
        return
    with progress_bar(description, total) as update:
        yield update


def _version(value: bool) -> None:
    if value:
        typer.echo(f"kinetrack {kinetrack.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks instead of one-line errors.")] = False,
) -> None:
    _state.quiet = quiet
    _state.debug = debug


def _parse_size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ValueError(f"--size must look like WIDTHxHEIGHT, e.g. 640x480; got {text!r}")
    return int(match.group(1)), int(match.group(2))


def _write_scene(video: synth.SyntheticVideo, out: Path, *, mp4: bool, flow: bool) -> None:
    with _progress(f"writing {out}", video.truth.n_frames) as progress:
        synth.save(video, out, mp4=mp4, flow=flow, progress=progress)


def _describe_scene(video: synth.SyntheticVideo, console: Console) -> None:
    truth = video.truth
    table = Table(title=repr(video), show_lines=False)
    for column in ("id", "starts moving", "first in view", "frames in view", "mean visibility"):
        table.add_column(column, justify="right")
    in_view = ~np.isnan(truth.boxes[..., 0])
    for k in range(truth.n_objects):
        seen = in_view[:, k]
        table.add_row(
            str(truth.ids[k]),
            str(truth.start_frames[k]) if truth.start_frames[k] < truth.n_frames - 1 else "never",
            str(truth.first_visible[k]) if truth.first_visible[k] >= 0 else "never",
            str(int(seen.sum())),
            f"{truth.visibility[seen, k].mean():.2f}" if seen.any() else "-",
        )
    console.print(table)


@app.command("synth")
@_friendly_errors
def synth_command(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder to write the scene to.")],
    frames: Annotated[int, typer.Option("--frames", "-n", help="Number of frames.")] = synth.SceneConfig.n_frames,
    size: Annotated[str, typer.Option(help="Frame size WIDTHxHEIGHT.")] = "640x480",
    camera: Annotated[str, typer.Option(help=f"Camera motion: {', '.join(synth.CAMERA_MOTIONS)}.")] = synth.SceneConfig.camera,
    objects: Annotated[int, typer.Option(help="Number of objects.")] = synth.SceneConfig.n_objects,
    entering: Annotated[int, typer.Option(help="How many objects enter the view instead of starting still.")] = 0,
    noise: Annotated[float, typer.Option(help="Sensor noise sigma in grey levels.")] = synth.SceneConfig.noise,
    structures: Annotated[int, typer.Option(help="Static walls, poles and boxes nearer than the ground (parallax under a translating camera: --camera track or shake).")] = 0,
    dynamic: Annotated[list[str] | None, typer.Option("--dynamic", help=f"A region of dynamic texture, repeatable: {', '.join(synth.DYNAMIC_TEXTURES)}.")] = None,
    articulated: Annotated[int, typer.Option(help="How many objects are articulated figures (a body and two swinging limbs).")] = 0,
    group_size: Annotated[int, typer.Option(help="Objects that do not enter come in groups of this many, side by side, separating.")] = 1,
    motion_blur: Annotated[float, typer.Option(help="Fraction of the frame interval the shutter is open (0: no blur).")] = 0.0,
    jpeg_quality: Annotated[int | None, typer.Option(help="JPEG round trip of every frame at this quality (1-100).")] = None,
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    mp4: Annotated[bool, typer.Option("--mp4/--no-mp4", help="Also write video.mp4.")] = False,
    flow: Annotated[bool, typer.Option("--flow/--no-flow", help="Write the true flow fields.")] = True,
) -> None:
    """Render a synthetic scene and write it with its ground truth."""
    config = synth.SceneConfig(
        size=_parse_size(size), n_frames=frames, camera=camera, n_objects=objects,  # type: ignore[arg-type]
        entering=entering, noise=noise, structures=structures, dynamic_textures=tuple(dynamic or ()),
        articulated=articulated, group_size=group_size, motion_blur=motion_blur, jpeg_quality=jpeg_quality, rng=seed,
    )
    video = synth.render(config)
    _write_scene(video, out, mp4=mp4, flow=flow)
    console = _console()
    if not _state.quiet:
        _describe_scene(video, console)
    console.print(f"wrote {out}")


@app.command("info")
@_friendly_errors
def info_command(
    source: Annotated[str, typer.Argument(help="Video file, image folder, glob pattern or camera index.")],
) -> None:
    """Print the size, frame rate, frame count and codec of a video source."""
    with open_video(int(source) if source.isdigit() else source) as video:
        table = Table(show_header=False, title=video.description)
        width, height = video.size
        table.add_row("size", f"{width}x{height}")
        table.add_row("fps", f"{video.fps:g}")
        table.add_row("frames", "unknown" if video.frame_count is None else str(video.frame_count))
        table.add_row("codec", video.codec or "-")
        _console().print(table)


@app.command("flow")
@_friendly_errors
def flow_command(
    image0: Annotated[Path, typer.Argument(help="First image.")],
    image1: Annotated[Path, typer.Argument(help="Second image.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where to write the flow (.flo).")],
    png: Annotated[Path | None, typer.Option(help="Also write the Middlebury colour coding here.")] = None,
    method: Annotated[str, typer.Option(help=f"Flow method: {', '.join(sorted(flow.METHODS))}.")] = "fast",
) -> None:
    """Estimate the dense optical flow from IMAGE0 to IMAGE1."""
    field = flow.dense(read_image(image0), read_image(image1), method=method)
    write_flo(out, field)
    if png is not None:
        write_image(png, flow.flow_to_colour(field))
    magnitude = np.hypot(field[..., 0], field[..., 1])
    _console().print(f"{field.shape[1]}x{field.shape[0]} flow, median |flow| {np.median(magnitude):.2f} px, max {magnitude.max():.2f} px -> {out}")


@app.command("detect")
@_friendly_errors
def detect_command(
    source: Annotated[str, typer.Argument(help="Video file, image folder, glob pattern or camera index.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for events.json (and masks/), statistics.png, overlay.mp4, run.json.")],
    threshold: Annotated[float | None, typer.Option(help=f"b: the log-likelihood ratio that declares an object (default {DetectorConfig.threshold:g}).")] = None,
    far: Annotated[float | None, typer.Option(help="Instead of b: false declarations per frame allowed on a scene with nothing moving.")] = None,
    max_frames: Annotated[int | None, typer.Option(help="Stop after this many frames.")] = None,
) -> None:
    """Declare moving objects with minimum delay (the pass without a map; `run` does everything)."""
    if threshold is not None and far is not None:
        raise ValueError("give --threshold or --far, not both")
    settings = PipelineConfig(
        detector=DetectorConfig() if threshold is None else DetectorConfig(threshold=threshold),
        mapping=MapConfig(enabled=False),
        output=OutputConfig(max_frames=max_frames),
    )
    if far is not None:
        settings = _calibrated(settings, source, far)
    sinks = [EventsSink(), StatisticsPlotSink(), OverlaySink()]  # the same loop as `run`, fewer files
    with _progress("detecting", 0) as progress:
        result = Pipeline(settings).run(_source(source), out, progress=progress, sinks=sinks)
    _console().print(f"{len(result.events)} declarations in {result.frames} frames -> {out}")


@app.command("map")
@_friendly_errors
def map_command(
    scans: Annotated[Path, typer.Argument(help="Laser scans with poses (.mat, Intel layout).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for map.png and map.npz.")],
    resolution: Annotated[float, typer.Option(help="Cell size of the rendered picture (metres).")] = 0.05,
    semantic: Annotated[bool, typer.Option("--semantic/--occupancy", help="Map the endpoints' classes instead of occupancy.")] = False,
    free_spacing: Annotated[float, typer.Option(help="Free samples every this many metres along each ray.")] = 0.3,
) -> None:
    """Build a continuous GP map from laser scans and render it."""
    from kinetrack.mapping import OccupancyMap, SemanticMap, scans_to_samples

    data = read_laser_scans(scans)
    console = _console()
    if semantic:
        if data.classes is None:
            raise ValueError(f"{scans} has no class labels (a third row per scan); drop --semantic")
        samples = scans_to_samples(data.poses, data.scans, free_spacing=None, classes=data.classes)
        labels = samples.classes - samples.classes.min()
        model = SemanticMap(int(labels.max()) + 1)
    else:
        samples = scans_to_samples(data.poses, data.scans, free_spacing=free_spacing)
        labels = samples.occupied
        model = OccupancyMap()
    with console.status(f"fitting a map to {len(samples)} samples from {len(data)} scans"):
        model.fit(samples.points, labels)
        raster = model.render(resolution=resolution)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "map.npz")
    plot_map(raster, out / "map.png", title=scans.stem)
    h, w = raster.variance.shape
    console.print(f"{model.n_tiles} tiles, {w}x{h} cells at {resolution:g} m -> {out / 'map.png'}, {out / 'map.npz'}")


@app.command("track")
@_friendly_errors
def track_command(
    detections: Annotated[Path, typer.Argument(help="MOTChallenge detections (det.txt).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where to write the tracks (MOTChallenge).")],
    cost: Annotated[str, typer.Option(help="Association cost: iou or mahalanobis.")] = TrackerConfig.cost,
    association: Annotated[str, typer.Option(help="gnn, greedy or jpda.")] = TrackerConfig.association,
    min_iou: Annotated[float, typer.Option(help="IoU gate.")] = TrackerConfig.min_iou,
    min_hits: Annotated[int, typer.Option(help="Updates before a track is reported.")] = TrackerConfig.min_hits,
    max_age: Annotated[int, typer.Option(help="Frames without update before a track is deleted (SORT: 1).")] = TrackerConfig.max_age,
    keep_confirmed: Annotated[bool, typer.Option(help="A confirmed track missed for a frame is reported at its next detection (SORT: no).")] = TrackerConfig.keep_confirmed,
    min_score: Annotated[float, typer.Option(help="Ignore detections scoring below this.")] = TrackerConfig.min_score,
) -> None:
    """Track the boxes of a detection file; write the confirmed tracks."""
    config = TrackerConfig(cost=cost, association=association, min_iou=min_iou, min_hits=min_hits, max_age=max_age, keep_confirmed=keep_confirmed, min_score=min_score)  # type: ignore[arg-type]
    tracks = track_records(read_mot(detections, strict=True), config)
    write_mot(out, tracks)
    _console().print(f"{len(np.unique(tracks.ids))} tracks, {len(tracks)} boxes -> {out}")


eval_app = typer.Typer(help="Score outputs against ground truth.", no_args_is_help=True)
app.add_typer(eval_app, name="eval")


@eval_app.command("mot")
@_friendly_errors
def eval_mot_command(
    gt: Annotated[Path, typer.Argument(help="Ground truth (MOTChallenge gt.txt).")],
    tracks: Annotated[Path, typer.Argument(help="Tracker output (MOTChallenge).")],
    iou: Annotated[float, typer.Option(help="Minimum IoU of a match.")] = 0.5,
) -> None:
    """Print CLEAR MOT and identity metrics."""
    metrics = mot_metrics(read_mot(gt), read_mot(tracks), min_iou=iou)
    table = Table(title=f"{tracks} vs {gt}")
    for name in ("MOTA", "MOTP", "IDF1", "IDP", "IDR", "FP", "FN", "IDSW", "FM", "MT", "PT", "ML"):
        table.add_column(name, justify="right")
    m = metrics
    table.add_row(
        *(f"{100 * v:.1f}" for v in (m.mota, m.motp, m.idf1, m.idp, m.idr)),
        *(str(v) for v in (m.false_positives, m.false_negatives, m.id_switches, m.fragmentations, m.mostly_tracked, m.partially_tracked, m.mostly_lost)),
    )
    _console().print(table)


def _calibrated(settings: PipelineConfig, source: str, far: float) -> PipelineConfig:
    """``settings`` with the threshold b that gives ``far`` false alarms per frame at the
    source's frame size."""
    with open_video(_source(source)) as video:
        size = video.size
    with _console(stderr=True).status(f"calibrating b for {far:g} false alarms per frame at {size[0]}x{size[1]}"):
        b = threshold_for_false_alarm_rate(far, size=size, config=settings.detector)
    _console(stderr=True).print(f"threshold b = {b:.0f} for {far:g} false alarms per frame")
    return dataclasses.replace(settings, detector=dataclasses.replace(settings.detector, threshold=b))


def _source(text: str) -> str | int:
    return int(text) if text.isdigit() else text


def _resolve(config: Path | None, **flags: Any) -> PipelineConfig:
    """The one place where defaults, the TOML file and flags meet (flags win)."""
    names = {"threshold": "detector.threshold", "max_frames": "output.max_frames", "stabilized": "output.stabilized", "overlay": "output.overlay", "report": "output.report", "threads": "execution.threads"}
    return resolve_config(config, overrides={names[k]: v for k, v in flags.items() if v is not None})


# help texts are rich markup (typer renders them): a "[name]" of plain text is escaped, or it
# is taken for a style tag and vanishes from the help
_CONFIG_HELP = escape("TOML file with [detector], [tracking], [mapping], [output], [execution] tables (see `kinetrack config --show`).")


def _print_run(result: RunResult, console: Console) -> None:
    table = Table(title=f"{result.source}: {result.frames} frames at {result.throughput:.1f} frames/s")
    for column in ("frame", "moving since", "box (x y w h)", "log Λ", "track"):
        table.add_column(column, justify="right")
    for e in result.events:
        table.add_row(str(e.frame), str(e.change_frame), " ".join(f"{v:.0f}" for v in e.box), f"{e.log_likelihood_ratio:.0f}", str(e.track or "-"))
    console.print(table)
    for problem in result.problems:
        console.print(f"[yellow]warning:[/yellow] frame {problem.index}: {escape(problem.reason)}", markup=True)
    console.print(f"{len(result.events)} declarations, {len(np.unique(result.tracks.ids))} tracks -> {result.out_dir} ({', '.join(sorted(result.files))})")


@app.command("run")
@_friendly_errors
def run_command(
    source: Annotated[str, typer.Argument(help="Video file, image folder, glob pattern or camera index.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the run's files.")],
    config: Annotated[Path | None, typer.Option("--config", "-c", help=_CONFIG_HELP)] = None,
    threshold: Annotated[float | None, typer.Option(help="b: the log-likelihood ratio that declares an object.")] = None,
    far: Annotated[float | None, typer.Option(help="Instead of b: false declarations per frame allowed on a scene with nothing moving (calibrated on a synthetic null scene).")] = None,
    max_frames: Annotated[int | None, typer.Option(help="Stop after this many frames.")] = None,
    stabilized: Annotated[bool | None, typer.Option("--stabilized/--no-stabilized", help="Also write stabilized.mp4.")] = None,
    threads: Annotated[int | None, typer.Option(help="1: one thread; 2: the next frame's motion is measured on a second one; 3: the overlay and masks are also written on a third (same outputs). Default: 2 where there are two cores.")] = None,
) -> None:
    """Detect, track and map what moves in SOURCE; write events, tracks, videos, map and report."""
    if threshold is not None and far is not None:
        raise ValueError("give --threshold or --far, not both")
    settings = _resolve(config, threshold=threshold, max_frames=max_frames, stabilized=stabilized, threads=threads)
    if far is not None:
        settings = _calibrated(settings, source, far)
    with _progress("kinetrack run", 0) as progress:
        result = Pipeline(settings).run(_source(source), out, progress=progress, sinks=run_sinks(settings))
    _print_run(result, _console())


@app.command("stabilize")
@_friendly_errors
def stabilize_command(
    source: Annotated[str, typer.Argument(help="Video file, image folder, glob pattern or camera index.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="The stabilised video (.mp4).")],
    max_frames: Annotated[int | None, typer.Option(help="Stop after this many frames.")] = None,
) -> None:
    """Warp every frame of SOURCE into its first frame (background homographies from dense flow)."""
    with _progress("stabilizing", 0) as progress:
        result = stabilize(_source(source), out, max_frames=max_frames, progress=progress)
    _console().print(f"{len(result.fitted)} frames -> {result.path}" + (f" ({result.reason})" if not result.ok else ""))


@app.command("config")
@_friendly_errors
def config_command(
    show: Annotated[bool, typer.Option("--show", help="Print the effective configuration as TOML.")] = False,
    config: Annotated[Path | None, typer.Option("--config", "-c", help=_CONFIG_HELP)] = None,
    threshold: Annotated[float | None, typer.Option(help="b, as for `kinetrack run`.")] = None,
    max_frames: Annotated[int | None, typer.Option(help="As for `kinetrack run`.")] = None,
) -> None:
    """Check a configuration (defaults < --config FILE < flags); --show prints the result."""
    settings = _resolve(config, threshold=threshold, max_frames=max_frames)
    if show:
        typer.echo(config_to_toml(settings), nl=False)
    else:
        _console().print(f"configuration OK ({config or 'defaults'}); --show prints it")


def _serve_address(serve: str) -> tuple[str, int]:
    """``--serve``'s ``[HOST:]PORT`` as (host, port); a port alone is loopback only."""
    host, _, port = serve.rpartition(":")
    if not port.isdigit():
        raise ValueError(f"--serve must look like [HOST:]PORT, e.g. 8080 or 127.0.0.1:8080; got {serve!r}")
    return host or "127.0.0.1", int(port)


def _event_sinks(out: Path, *, events: Path | None, webhook: str | None, command: str | None, mqtt: str | None, clip: float | None) -> list:
    """``kinetrack watch``'s event sinks: JSON lines on stdout, then those its options ask for."""
    import sys

    from kinetrack.live import ClipSink, CommandSink, JsonLinesSink, MqttSink, WebhookSink

    sinks = [JsonLinesSink(sys.stdout)]
    if events is not None:
        sinks.append(JsonLinesSink(events))
    if webhook is not None:
        sinks.append(WebhookSink(webhook))
    if command is not None:
        sinks.append(CommandSink(command))
    if mqtt is not None:
        sinks.append(MqttSink(mqtt))
    if clip is not None:
        sinks.append(ClipSink(out, clip))
    return sinks


@app.command("watch")
@_friendly_errors
def watch_command(
    source: Annotated[str, typer.Argument(help="Camera index, stream URL (rtsp://, http(s):// MJPEG or any stream FFmpeg reads, udp://) or a video file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder: events.jsonl, masks/, run.json.")],
    config: Annotated[Path | None, typer.Option("--config", "-c", help=_CONFIG_HELP + escape(" Also [zones] (name = [[x, y], ...]) and [mask] (polygons = [...])."))] = None,
    threshold: Annotated[float | None, typer.Option(help="b: the log-likelihood ratio that declares an object.")] = None,
    events: Annotated[Path | None, typer.Option("--events", help="Also append each event to this JSON-lines file (synced line by line).")] = None,
    webhook: Annotated[str | None, typer.Option("--webhook", help="POST each event as JSON to this URL (retried with backoff; never holds up the frames).")] = None,
    command: Annotated[str | None, typer.Option("--exec", help="Run this shell command per event, the event's JSON on its stdin and in $KINETRACK_EVENT.")] = None,
    clip: Annotated[float | None, typer.Option("--clip", help="Save a clip of this many seconds before and after each event (DIR/clips).")] = None,
    serve: Annotated[str | None, typer.Option("--serve", help="Serve a live page (overlay, statistic, events) on [HOST:]PORT (host 127.0.0.1 unless given). It has no authentication.")] = None,
    mqtt: Annotated[str | None, typer.Option("--mqtt", help="Publish each event on HOST[:PORT]/TOPIC (needs the live extra: paho-mqtt).")] = None,
    mask: Annotated[Path | None, typer.Option("--mask", help="Black-and-white image of the view: nothing is declared where it is black.")] = None,
    realtime: Annotated[bool, typer.Option("--realtime", help="Play a video file at its own frame rate, dropping frames when behind (a rehearsal of a live feed).")] = False,
    duration: Annotated[float | None, typer.Option(help="Stop after this many seconds.")] = None,
    max_frames: Annotated[int | None, typer.Option(help="Stop after this many processed frames.")] = None,
    reconnect: Annotated[bool, typer.Option("--reconnect/--no-reconnect", help="Reopen a lost stream, with backoff.")] = True,
    threads: Annotated[int | None, typer.Option(help="1: one thread, each frame processed as soon as it is taken (the lowest latency); 2: each frame waits for the next, whose motion is measured on a second thread meanwhile (more frames processed, fewer dropped). Default: 2 where there are two cores.")] = None,
) -> None:
    """Watch SOURCE live: print each moving object as a JSON line the moment it is declared."""
    import signal

    from kinetrack.live import LivePage, LiveRunner, StreamReader, mask_of, read_mask, read_zones

    settings = _resolve(config, threshold=threshold, max_frames=max_frames, threads=threads)
    zones, polygons = read_zones(config) if config is not None else (None, [])
    address = _serve_address(serve) if serve is not None else None
    console = _console(stderr=True)
    reader = StreamReader(_source(source), realtime=realtime, reconnect=reconnect)  # the source first: a stream that does not open leaves nothing behind
    try:
        ignore = mask_of(polygons, reader.size) if polygons else None
        if mask is not None:
            image = read_mask(mask, reader.size)
            ignore = image if ignore is None else ignore | image
        sinks = _event_sinks(out, events=events, webhook=webhook, command=command, mqtt=mqtt, clip=clip)
        if address is not None:
            page = LivePage(*address, threshold=settings.detector.threshold)
            sinks.append(page)
            if address[0] not in ("127.0.0.1", "localhost", "::1"):
                console.print(f"[yellow]warning:[/yellow] the live page at {escape(page.url)} is open to the network and has no authentication", markup=True)
            elif not _state.quiet:
                console.print(f"live page: {page.url}")
        runner = LiveRunner(settings, sinks=sinks, ignore=ignore, zones=zones)
        if not _state.quiet:
            console.print(f"watching {reader.description} ({reader.size[0]}x{reader.size[1]} at {reader.fps:g} frames/s); Ctrl-C stops")
        previous = {s: signal.signal(s, lambda *_: runner.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            summary = runner.run(reader, out, duration=duration)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    finally:
        reader.close()
    latency = summary.latency_ms
    console.print(
        f"{summary.stopped_by}: {summary.frames} frames processed at {summary.throughput:.1f} frames/s, {summary.dropped} dropped, {summary.reconnects} reconnects, "
        f"{summary.events} events" + (f" (latency median {latency['median']:.0f} ms, p99 {latency['p99']:.0f} ms)" if latency else "") + f" -> {summary.out_dir}"
    )
    if summary.error is not None:
        raise ValueError(summary.error)


@app.command("batch")
@_friendly_errors
def batch_command(
    pattern: Annotated[str, typer.Argument(help='Videos: a quoted glob pattern, e.g. "videos/*.mp4".')],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder: one subfolder per video, batch.json and batch.csv.")],
    config: Annotated[Path | None, typer.Option("--config", "-c", help=_CONFIG_HELP)] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes of a local Dask cluster (default: one per CPU).")] = None,
    scheduler: Annotated[str | None, typer.Option(help="Address of an existing Dask scheduler, instead of a local cluster.")] = None,
    threshold: Annotated[float | None, typer.Option(help="b, as for `kinetrack run`.")] = None,
    max_frames: Annotated[int | None, typer.Option(help="Stop each video after this many frames.")] = None,
) -> None:
    """Run the pipeline on many videos on Dask; a rerun skips videos already done."""
    from kinetrack.batch import run_batch

    settings = _resolve(config, threshold=threshold, max_frames=max_frames)
    with _progress("videos", 0) as progress:
        result = run_batch(pattern, out, config=settings, workers=workers, scheduler=scheduler, progress=progress)
    table = Table(title=f"batch -> {out}")
    for column in ("video", "status", "frames", "declarations", "seconds", "error"):
        table.add_column(column)
    for o in result.outcomes:
        table.add_row(o.source, o.status, str(o.frames), str(o.declarations), f"{o.seconds:.1f}", o.error or "")
    console = _console()
    console.print(table)
    console.print(f"{sum(o.status == 'done' for o in result.outcomes)} done, {sum(o.status == 'skipped' for o in result.outcomes)} skipped (already complete), {len(result.failed)} failed -> {result.summary}")
    if result.failed:
        raise typer.Exit(1)


DEMO_SHEET_FRAMES = 8


@app.command("demo")
@_friendly_errors
def demo_command(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the demo's outputs.")] = Path("results/demo"),
) -> None:
    """Render the default synthetic scene, run the whole pipeline on it and score it against
    the scene's ground truth (detection delay and FAR, MOTA/IDF1, map AUC)."""
    video = synth.render(synth.SceneConfig())
    console = _console()
    if not _state.quiet:
        _describe_scene(video, console)
    scene = out / "scene"
    _write_scene(video, scene, mp4=True, flow=False)
    truth = video.truth
    indices = np.linspace(0, truth.n_frames - 1, DEMO_SHEET_FRAMES).round().astype(int)
    moving = np.arange(truth.n_frames)[:, None] > truth.start_frames[None, :]
    write_image(scene / "contact_sheet.png", contact_sheet(video.frames, list(indices), boxes=truth.boxes, ids=truth.ids, moving=moving))
    with _progress("kinetrack demo", 0) as progress:
        settings = PipelineConfig()
        result = Pipeline(settings).run(video, out, progress=progress, truth=video.truth, sinks=run_sinks(settings))
    _print_run(result, console)
    s = result.scores
    table = Table(title="against the scene's ground truth")
    for column in ("declared", "FAR", "mean delay (frames)", "MOTA", "IDF1", "map AUC"):
        table.add_column(column, justify="right")
    table.add_row(f"{100 * s['detection_rate']:.0f} %", f"{s['false_alarm_rate']:.2f}", f"{s['mean_delay']:.1f}", f"{100 * s['mota']:.1f}", f"{100 * s['idf1']:.1f}", f"{s['map_auc']:.3f}")
    console.print(table)
    console.print(f"report: {result.files.get('report.html', '-')}; the scene and its ground truth: {scene}")


def _compile_mean_shift(rng: np.random.Generator) -> None:
    """The mean-shift tracker's kernels (the pipeline's fallback), with each kernel it can climb."""
    from kinetrack.density import KERNELS
    from kinetrack.tracking import MeanShiftConfig, MeanShiftTracker

    target = np.zeros((64, 64, 3), np.uint8)
    target[20:44, 16:48] = rng.integers(0, 256, (24, 32, 3))
    for kernel in KERNELS:
        try:
            tracker = MeanShiftTracker(MeanShiftConfig(kernel=kernel))
        except ValueError:
            continue  # no shadow (uniform)
        tracker.start(target, (16, 20, 32, 24))
        tracker.update(np.roll(target, 2, axis=1))


@app.command("compile")
@_friendly_errors
def compile_command() -> None:
    """Compile the numba kernels (optical flow, robust homography, Kalman filters, mean shift) for this machine, once: they
    are cached next to the package, so that no run pays for it (a first run would spend some
    4-12 s compiling). ``make demo`` and ``make test`` run it when they install the package."""
    import time

    from kinetrack.tracking import constant_velocity, kalman_predict, kalman_update

    start = time.perf_counter()
    rng = np.random.default_rng(0)
    image = rng.random((64, 64)).astype(np.float32)
    moved = np.roll(image, 1, axis=1)
    flow.dis(image, moved)
    flow.lucas_kanade(image, moved)
    flow.tvl1(image, moved, warps=1, iterations=1)
    flow.track_points(image, moved, np.array([[32.0, 32.0]]))
    src = rng.uniform(0, 64, (40, 2))
    for method in ("magsac", "ransac"):  # the background's homography (every loss shares the kernels)
        geometry.find_homography(src, src + 1.0, method=method, refine=None, rng=0)
    model = constant_velocity(2)
    x, P = kalman_predict(np.zeros(4), np.eye(4), model)
    kalman_update(x, P, np.zeros(2), model)
    _compile_mean_shift(rng)
    if not _state.quiet:
        _console().print(f"numba kernels compiled and cached in {time.perf_counter() - start:.1f} s")


FFMPEG_QUIET = "-8"  # AV_LOG_QUIET: the tool reports decoding failures itself, in one line


def main() -> None:
    """Entry point of the ``kinetrack`` script."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", FFMPEG_QUIET)
    app()

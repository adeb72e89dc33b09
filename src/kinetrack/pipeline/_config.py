"""The pipeline's settings: one frozen config of nested per-stage configs, read from TOML and
overridden by command-line flags, resolved in one place (:func:`resolve_config`)."""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from kinetrack._files import read_toml
from kinetrack.detection import DetectorConfig
from kinetrack.tracking import HybridConfig

__all__ = ["ExecutionConfig", "MapConfig", "OutputConfig", "PipelineConfig", "config_to_toml", "resolve_config"]

MAP_REFERENCE_WIDTH = 640  # px: the map's defaults are 10 px samples and 100 px per unit up to this frame width, scaled beyond


@dataclass(frozen=True, kw_only=True)
class MapConfig:
    """The dynamic-occupancy map of where tracked objects were, on the stabilised plane.

    The plane is frame 0's image plane; map units are ``pixels_per_unit`` pixels, so the
    :class:`kinetrack.mapping.OccupancyMap` defaults (0.1 cells, 0.2 length scale, 1.0 tiles)
    mean 10, 20 and 100 px at the default scale.

    Parameters
    ----------
    enabled : bool
    every : int
        Sample the view every this many frames.
    spacing : float or None
        Pixels between samples of the view (free where no track is, occupied inside tracks).
        None: 10 px, and the frame's width / 64 for frames wider than 640 px.
    pixels_per_unit : float or None
        None: 100 px, and the frame's width / 6.4 for frames wider than 640 px.
    resolution : float
        Cell size of the rendered ``map.png``, in map units.

    Notes
    -----
    By default the map's scale follows frames wider than 640 px (:meth:`for_width`): the map of
    a view has as many cells and tiles at 3840 px as at 640 px, so its fit at the end of a run
    costs the same. At a fixed 100 px per unit a 3840×2160 view held some 960 tiles, and four
    frames of it took 99 s to fit (2026-12-21, one core), against a second at 640×480.
    Narrower frames keep 10 px and 100 px (a finer map of a small view would cost more than
    its 640 px one and tell no more).

    Examples
    --------
    >>> MapConfig().for_width(1920).pixels_per_unit
    300.0
    >>> MapConfig(spacing=8.0).for_width(1920).spacing
    8.0
    >>> MapConfig().for_width(320).pixels_per_unit
    100.0
    """

    enabled: bool = True
    every: int = 3
    spacing: float | None = None
    pixels_per_unit: float | None = None
    resolution: float = 0.1

    def __post_init__(self) -> None:
        if not (isinstance(self.every, int) and self.every >= 1):
            raise ValueError(f"mapping.every must be a positive int; got {self.every!r}")
        for name in ("spacing", "pixels_per_unit", "resolution"):
            value = getattr(self, name)
            if not (value is None and name != "resolution") and not (isinstance(value, int | float) and not isinstance(value, bool) and value > 0):
                raise ValueError(f"mapping.{name} must be a positive number{'' if name == 'resolution' else ' or None (scaled to the frame)'}; got {value!r}")

    def for_width(self, width: int) -> MapConfig:
        """This config with ``spacing`` and ``pixels_per_unit`` set for frames ``width`` px
        wide where they are None (a 640 px frame's 10 and 100 px, scaled for wider ones)."""
        scale = max(width / MAP_REFERENCE_WIDTH, 1.0)
        return dataclasses.replace(
            self,
            spacing=float(self.spacing) if self.spacing is not None else 10.0 * scale,
            pixels_per_unit=float(self.pixels_per_unit) if self.pixels_per_unit is not None else 100.0 * scale,
        )


@dataclass(frozen=True, kw_only=True)
class OutputConfig:
    """Which files a run writes (events.json, tracks.txt, run.json and the map always).

    The drawings (``overlay``, ``report``) are sinks of :mod:`kinetrack.report`, which
    :func:`kinetrack.report.run_sinks` adds as these ask (the command line does);
    :func:`kinetrack.pipeline.default_sinks` reads ``stabilized``.

    Parameters
    ----------
    overlay : bool
        ``overlay.mp4``: masks, boxes, ids and the statistic against its threshold.
    stabilized : bool
        ``stabilized.mp4``: every frame warped into frame 0.
    report : bool
        ``report.html`` (with ``statistics.png``, ``map.png`` and declaration thumbnails).
    max_frames : int or None
        Stop after this many frames.
    """

    overlay: bool = True
    stabilized: bool = False
    report: bool = True
    max_frames: int | None = None

    def __post_init__(self) -> None:
        if self.max_frames is not None and not (isinstance(self.max_frames, int) and self.max_frames >= 2):
            raise ValueError(f"output.max_frames must be an int >= 2; got {self.max_frames!r}")


@dataclass(frozen=True, kw_only=True)
class ExecutionConfig:
    """How a run uses the machine (never what it computes: the outputs are the same).

    Parameters
    ----------
    threads : int or None
        1: everything on the caller's thread (the reference of the speed benchmarks). 2 or
        more: the next frame is read ahead and its motion (flow and background homography)
        measured on a second thread while this frame's brightness residual, evidence, objects
        and outputs are worked out (:meth:`kinetrack.detection.MinimumDelayDetector.update`,
        ``upcoming``). 3 or more: also the sinks' per-frame work (overlay, masks, stabilised
        video) on a third thread, a few frames behind; no more threads than that. None: 2
        where the machine has two cores or more (``kinetrack batch``, which runs a video per
        core, gives each 1).

    Notes
    -----
    The third thread is not the default: on two cores (2026-12-24, passes interleaved with
    two threads) it took 640x480 from 25-26 to 22 frames/s and 1280x720 from 17.8 to 15.5,
    and gave 1920x1080 7-10 % (12.4 -> 13.3, 14.8 -> 16.3): three busy threads on two cores
    cost more than the outputs' time they free. It is for machines with more cores (not
    measured here).
    """

    threads: int | None = None

    def __post_init__(self) -> None:
        if self.threads is not None and not (isinstance(self.threads, int) and not isinstance(self.threads, bool) and self.threads >= 1):
            raise ValueError(f"execution.threads must be None (the cores there are) or an int >= 1; got {self.threads!r}")

    @property
    def read_ahead(self) -> bool:
        """Whether the next frame's motion is measured on a second thread."""
        return (os.cpu_count() or 1) >= 2 if self.threads is None else self.threads >= 2

    @property
    def threaded_outputs(self) -> bool:
        """Whether the sinks' per-frame work runs on a thread of its own (``threads`` >= 3)."""
        return self.threads is not None and self.threads >= 3


@dataclass(frozen=True, kw_only=True)
class PipelineConfig:
    """Every setting of a run, one section per stage.

    Sections: ``detector`` (:class:`kinetrack.detection.DetectorConfig`), ``tracking``
    (:class:`kinetrack.tracking.HybridConfig`), ``mapping`` (:class:`MapConfig`), ``output``
    (:class:`OutputConfig`), ``execution`` (:class:`ExecutionConfig`).

    Examples
    --------
    >>> config = resolve_config(overrides={"detector.threshold": 4000, "output.overlay": False})
    >>> config.detector.threshold, config.output.overlay, config.tracking.max_age
    (4000.0, False, 20)
    >>> resolve_config(overrides={"detector.treshold": 1})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: unknown setting 'detector.treshold' (from overrides); the detector section has: threshold, drift, saturation, min_area, ..., colour_refinement, rng
    """

    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracking: HybridConfig = field(default_factory=HybridConfig)
    mapping: MapConfig = field(default_factory=MapConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)


def _field_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _coerce(value: Any, kind: Any, name: str, origin: str) -> Any:
    """Check ``value`` against the annotation ``kind``; ints are accepted for floats."""
    args = typing.get_args(kind)
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        kinds = [a for a in args if a is not type(None)]
        errors = []
        for k in kinds:
            try:
                return _coerce(value, k, name, origin)
            except ValueError as error:
                errors.append(error)
        raise errors[0]
    if typing.get_origin(kind) is Literal:
        if value not in args:
            raise ValueError(f"{name} must be one of {list(args)} (from {origin}); got {value!r}")
        return value
    if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if kind in (int, bool, str) and type(value) is kind:
        return value
    expected = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(kind, str(kind))
    raise ValueError(f"{name} must be {expected} (from {origin}); got {value!r}")


def _section_names() -> dict[str, type]:
    return {f.name: f.default_factory for f in dataclasses.fields(PipelineConfig)}  # type: ignore[misc]


def _apply(values: dict[str, dict[str, Any]], settings: dict[str, Any], origin: str) -> None:
    sections = _section_names()
    for key, value in settings.items():
        section, _, name = key.partition(".")
        if section not in sections:
            raise ValueError(f"unknown section {section!r} in {key!r} (from {origin}); sections: {', '.join(sections)}")
        fields = _field_types(sections[section])
        if name not in fields:
            raise ValueError(f"unknown setting {key!r} (from {origin}); the {section} section has: {', '.join(fields)}")
        values[section][name] = _coerce(value, fields[name], key, origin)


LIVE_SECTIONS = frozenset({"zones", "mask"})  # read by kinetrack.live.read_zones (`kinetrack watch`), not by the pass


def _flatten(table: dict[str, Any], origin: str) -> dict[str, Any]:
    flat = {}
    for section, body in table.items():
        if section in LIVE_SECTIONS:
            continue
        if not isinstance(body, dict):
            raise ValueError(f"{section!r} must be a [section] table (from {origin}); got {body!r}")
        for name, value in body.items():
            flat[f"{section}.{name}"] = value
    return flat


def resolve_config(file: str | os.PathLike[str] | None = None, *, overrides: dict[str, Any] | None = None) -> PipelineConfig:
    """The effective configuration: defaults, then the TOML ``file``, then ``overrides``.

    Parameters
    ----------
    file : path-like, optional
        TOML with ``[detector]``, ``[tracking]``, ``[mapping]``, ``[output]``, ``[execution]`` tables (and
        ``[zones]``, ``[mask]`` for ``kinetrack watch``, which this leaves alone).
    overrides : dict, optional
        ``{"section.name": value}``, e.g. from command-line flags; ``None`` values are ignored
        (a flag that was not given).

    Raises
    ------
    ValueError
        Naming the key and its origin for an unknown key, a value of the wrong type or one the
        stage's config rejects; also for a file that is not valid TOML.
    FileNotFoundError
        If ``file`` does not exist.
    """
    values: dict[str, dict[str, Any]] = {name: {} for name in _section_names()}
    if file is not None:
        _apply(values, _flatten(read_toml(file), str(file)), str(file))
    _apply(values, {k: v for k, v in (overrides or {}).items() if v is not None}, "overrides")
    sections = {}
    for name, cls in _section_names().items():
        try:
            sections[name] = cls(**values[name])
        except ValueError as error:
            message = str(error)
            raise ValueError(message if message.startswith(f"{name}.") else f"{name}.{message}") from None
    return PipelineConfig(**sections)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def config_to_toml(config: PipelineConfig) -> str:
    """The configuration as TOML that :func:`resolve_config` reads back (None values, which
    TOML cannot hold, are written as comments)."""
    lines = []
    for section in dataclasses.fields(config):
        lines.append(f"[{section.name}]")
        for name, value in dataclasses.asdict(getattr(config, section.name)).items():
            lines.append(f"# {name} = (none)" if value is None else f"{name} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)

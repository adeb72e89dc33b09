"""Pictures and pages for people: contact sheets, overlays, statistic plots, map pictures and
the HTML report of a run, and the sinks that draw them as a run streams (:func:`run_sinks`)."""

from kinetrack.report._contact import contact_sheet
from kinetrack.report._detection import DetectionRecorder
from kinetrack.report._html import write_report
from kinetrack.report._maps import plot_map
from kinetrack.report._overlay import draw_overlay, thumbnail, track_colour
from kinetrack.report._plots import plot_statistics
from kinetrack.report._sinks import (
    MapPlotSink,
    OverlaySink,
    ReportSink,
    StatisticsPlotSink,
    run_sinks,
)

__all__ = [
    "DetectionRecorder",
    "MapPlotSink",
    "OverlaySink",
    "ReportSink",
    "StatisticsPlotSink",
    "contact_sheet",
    "draw_overlay",
    "plot_map",
    "plot_statistics",
    "run_sinks",
    "thumbnail",
    "track_colour",
    "write_report",
]


def __getattr__(name: str):
    if name == "track_color":  # the old spelling of track_colour, kept for one release (#20: the project spells it "colour")
        from kinetrack._deprecation import moved

        return moved("kinetrack.report.track_color", "kinetrack.report.track_colour", lambda: track_colour)
    raise AttributeError(f"module 'kinetrack.report' has no attribute {name!r}")

"""Pictures and pages for people: contact sheets, overlays, statistic plots, map pictures and
the HTML report of a run."""

from kinetrack.report._contact import contact_sheet
from kinetrack.report._detection import DetectionRecorder
from kinetrack.report._html import write_report
from kinetrack.report._maps import plot_map
from kinetrack.report._overlay import draw_overlay, thumbnail, track_color
from kinetrack.report._plots import plot_statistics

__all__ = ["DetectionRecorder", "contact_sheet", "draw_overlay", "plot_map", "plot_statistics", "thumbnail", "track_color", "write_report"]

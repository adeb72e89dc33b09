"""Pictures and pages for people: contact sheets, statistic plots, map pictures."""

from kinetrack.report._contact import contact_sheet
from kinetrack.report._detection import DetectionRecorder
from kinetrack.report._maps import plot_map
from kinetrack.report._plots import plot_statistics

__all__ = ["DetectionRecorder", "contact_sheet", "plot_map", "plot_statistics"]

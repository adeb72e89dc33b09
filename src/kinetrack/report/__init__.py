"""Pictures and pages for people: contact sheets now, the HTML run report later."""

from kinetrack.report._contact import contact_sheet

__all__ = ["contact_sheet"]

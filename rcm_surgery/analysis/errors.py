"""The one error type of the analysis: bad input, reported by ``rcm-analyze`` as a single line."""

from __future__ import annotations


class AnalysisError(Exception):
    """The bag, experiment or scene cannot be analysed (missing, unreadable, or lacking a required topic)."""

"""The sections of report.md, in order. A section's number is its place in SECTIONS, and
every cross-reference in the report is written ``ref(key)``, never as a number; each key
names the module of ``report.sections`` that renders the section."""

from __future__ import annotations

SECTIONS = (
    "claims",
    "comparison",
    "robust",
    "interpretation",
    "lyapunov",
    "metric_tables",
    "figures",
    "files",
    "realistic",
    "future",
)


def number(key: str) -> int:
    """The number of section ``key`` (1 for the first)."""
    return SECTIONS.index(key) + 1


def ref(key: str) -> str:
    """A cross-reference to section ``key``: "Section N"."""
    return f"Section {number(key)}"

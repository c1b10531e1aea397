"""Scenarios: the type, the presets (the paper's experiments and ours), files, and dotted
paths into them."""

from .files import from_dict, from_file, load, read_toml, resolve, scenario_document, scenario_toml
from .presets import PAPER_PRESETS, PRESETS, preset
from .scenario import Scenario

__all__ = [
    "PAPER_PRESETS", "PRESETS", "Scenario", "from_dict", "from_file", "load", "preset", "read_toml",
    "resolve", "scenario_document", "scenario_toml",
]  # fmt: skip

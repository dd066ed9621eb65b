"""Shared by the Python tests: make the study package importable without installing it."""

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO / "study") not in sys.path:
    sys.path.insert(0, str(REPO / "study"))

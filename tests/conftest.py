"""Shared pytest configuration (append new fixtures below; keep this file minimal)."""
import sys
from pathlib import Path

# `make test` installs the package in editable mode; this makes a bare `.venv/bin/pytest` from a
# checkout import the same sources without that step.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

"""Puts tests/synth on sys.path so the test modules can import synth_helpers."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

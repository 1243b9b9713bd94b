"""Where a model file named in the config is found (torch-free, so a build that runs the NumPy
completion never imports torch to locate its weights)."""
from __future__ import annotations

from pathlib import Path


def resolve_checkpoint(path: str) -> Path:
    """A config's model path: absolute as given; relative, the repository's file when it
    exists (the shipped assets/), else relative to the working directory."""
    p = Path(path)
    if not p.is_absolute():
        repo = Path(__file__).resolve().parents[2]
        p = (repo / p) if (repo / p).exists() else p.resolve()
    return p

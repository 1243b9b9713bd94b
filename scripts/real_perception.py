"""Dev check: perception of every real capture, to compare two trees label for label.

    PYTHONPATH=TREE .venv/bin/python scripts/real_perception.py [REAL_DIR]

Prints one JSON line: per capture the object count, a digest of the label image and the
excluded clusters (reason, pixels). REAL_DIR defaults to ../shared/data/real.
"""
import hashlib
import json
import sys
from pathlib import Path

from real2sim.config import InputConfig, PerceptionConfig
from real2sim.io.frame import load_frame
from real2sim.perception.geometric import perceive_geometric


def main():
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/real")
    out = {}
    for capture in sorted(p for p in root.iterdir() if (p / "color.png").exists()):
        frame = load_frame(capture / "color.png", capture / "depth.png",
                           str(capture / "intrinsics.json"), None, InputConfig())
        result = perceive_geometric(frame, PerceptionConfig(), complete=False)
        out[capture.name] = dict(objects=len(result.objects),
                                 labels=hashlib.sha1(result.labels.tobytes()).hexdigest()[:12],
                                 excluded=[(e.reason, e.pixel_count) for e in result.excluded])
    print(json.dumps(out))


if __name__ == "__main__":
    main()

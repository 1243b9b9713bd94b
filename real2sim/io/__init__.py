"""Input layer: colour/depth images (images.py), intrinsics and extrinsics (camera.py),
one checked RGB-D frame (frame.py) and atomic output writing (atomic.py)."""

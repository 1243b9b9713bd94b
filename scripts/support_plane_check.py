"""Dev check of the support plane: the table fitted on view 0 of each synth scene against the
generator's true table; prints the scenes where they differ (angle over 3 deg or offset
along the normal over 1 cm) and the count.

    .venv/bin/python scripts/support_plane_check.py DATA N
"""
import sys

import numpy as np

from real2sim.config import load_config
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.plane import fit_support_plane
from real2sim.synth.dataset import load_dataset
from real2sim.types import RGBDFrame


def main():
    ds = load_dataset(sys.argv[1])
    cfg = load_config('configs/eval.toml').perception
    wrong = 0
    for i in range(int(sys.argv[2])):
        scene = ds.load_scene(i)
        view = scene.views[0]
        frame = RGBDFrame(color=view.color, depth_m=view.depth_m, intrinsics=view.intrinsics)
        points, colors, _ = backproject_depth(frame)
        table = fit_support_plane(points, colors, frame, cfg)
        cam_from_table = np.linalg.inv(table.table_from_cam)
        cam_from_world = np.linalg.inv(view.world_from_cam)
        up = cam_from_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
        top = cam_from_world[:3, :3] @ np.array([0.0, 0.0, scene.table_top_z]) \
            + cam_from_world[:3, 3]
        angle = np.degrees(np.arccos(min(1.0, abs(float(cam_from_table[:3, 2] @ up)))))
        offset = float((cam_from_table[:3, 3] - top) @ up)
        if angle > 3 or abs(offset) > 0.01:
            wrong += 1
            print(f'{i} {scene.layout}: angle {angle:.1f} deg, offset {offset * 1e3:.1f} mm')
    print(f'{wrong} of {sys.argv[2]} scenes with another table')


if __name__ == '__main__':
    main()

"""CoACD settings on the grids the geometric backend really produces (the bundled example),
with and without the occupancy blur: `OMP_NUM_THREADS=1 taskset -c 0 .venv/bin/python
benchmarks/decomposition_pipeline_grids.py`. Prints, per setting, the CPU seconds of the
first three objects and (faces, parts, volume ratio, IoU, seconds) per object."""
import open3d, time, dataclasses, sys, numpy as np
from pathlib import Path
from scipy import ndimage
from real2sim.config import BuildConfig
from real2sim.io.frame import load_frame
from real2sim.perception.geometric import perceive_geometric
from real2sim.geometry.marching import extract_mesh
from real2sim.geometry.repair import make_watertight
from real2sim.geometry.decompose import decompose_uncached
from real2sim.geometry.quality import measure_decomposition
from real2sim.types import OccupancyGrid
cfg = BuildConfig()
E = Path("assets/examples/tabletop")
fr = load_frame(E/"color.png", E/"depth.png", None, None, cfg.input)
per = perceive_geometric(fr, cfg.perception)
print([o.grid.occupancy.shape for o in per.objects])
for sigma in [0.0, 1.0]:  # the blur here is a plain Gaussian at level 0.5
  for thr, hulls in [(0.04, 64), (0.08, 16), (0.12, 8)]:
    dc = dataclasses.replace(cfg.decomposition, threshold=thr, max_convex_hull=hulls)
    tot=0; res=[]
    for o in per.objects[:3]:
        g = o.grid
        occ = ndimage.gaussian_filter(g.occupancy.astype(np.float32), sigma) if sigma else g.occupancy
        m = make_watertight(extract_mesh(OccupancyGrid(occ, g.origin_box, g.voxel_size), cfg.mesh), cfg.mesh)
        t = time.process_time(); p, f = decompose_uncached(m, dc); dt = time.process_time()-t; tot+=dt
        q = measure_decomposition(m, p, samples=5000)
        res.append((len(m.faces), len(p), round(q['volume_ratio'],3), round(q['iou'],3), round(dt,1)))
    print(sigma, thr, hulls, round(tot,1), res, flush=True)

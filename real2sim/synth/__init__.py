"""Synthetic training and evaluation scenes (format: docs/data_format.md).

    from real2sim.synth.dataset import load_dataset      # the one loader (light imports)
    from real2sim.synth.generate import generate_dataset # shapes -> MuJoCo drop -> ray cast
    from real2sim.synth.config import SynthConfig

Nothing is imported here so that reading a data set does not pull in MuJoCo or open3d.
"""

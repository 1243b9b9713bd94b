"""`real2sim export`: a built scene folder as URDF, SDF or USD for other simulators."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from real2sim_cli.main import app, handles_errors, out


@app.command("export")
@handles_errors
def export(
    scene: Path = typer.Argument(..., help="a scene folder written by `real2sim build`"),
    format_name: str = typer.Option(..., "--format", help="urdf | sdf | usd"),
    out_dir: Optional[Path] = typer.Option(
        None, "--out", help="output folder [default: <SCENE>_<format> beside the scene]"),
    overwrite: bool = typer.Option(False, help="replace an existing output folder"),
    quiet: bool = typer.Option(False, help="print nothing on success"),
) -> None:
    """Write SCENE as URDF (PyBullet, Isaac, Drake), SDF (Gazebo) or USD (Isaac Sim)."""
    from real2sim.export.writer import export_scene
    result = export_scene(scene, format_name.lower(), out_dir, overwrite=overwrite)
    if not quiet:
        out.print(f"wrote {result.out_dir / result.entry} ({result.links} links, "
                  f"{result.colliders} colliders, {len(result.files)} files); what "
                  f"{result.format} keeps and drops: {result.out_dir / 'export.json'}",
                  highlight=False, soft_wrap=True)

"""Report for benchmarks/run.py: the machine, the tables (one function per table) and the
markdown of docs/benchmarks.md, from the results dict that benchmarks/stages.py measures.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

STAGE_COLUMNS = ("load", "perception", "meshing", "decomposition", "mass", "mjcf", "validation",
                 "render", "fidelity", "preview", "total", "decomposition_cpu", "total_cpu")
SUB_STAGES = ("backproject", "denoise", "plane", "segment", "boxes", "completion", "labels")
LOAD_WARNING = 1.5  # 1-minute load above this on 2 cores: the figures are pessimistic
NOTES_MARKER = "<!-- hand-written notes below: kept when benchmarks/run.py rewrites this file -->"


def describe_machine() -> dict:
    """nproc, CPU model, versions, OMP_NUM_THREADS and the git revision (no timestamps)."""
    import platform
    import subprocess
    from importlib.metadata import PackageNotFoundError, version
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in ("coacd", "open3d", "mujoco", "trimesh", "torch"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "absent"

    def git(*words):
        try:
            return subprocess.run(["git", *words], cwd=REPO, capture_output=True, text=True,
                                  timeout=10).stdout
        except (OSError, subprocess.SubprocessError):
            return ""
    dirty = [line[3:] for line in git("status", "--porcelain", "--", "real2sim").splitlines()
             if len(line) > 3]
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "versions": versions, "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset"),
            "git": git("rev-parse", "--short", "HEAD").strip(), "dirty": dirty}


def command_line(argv: list[str]) -> str:
    return " ".join([".venv/bin/python", "benchmarks/run.py", *argv])


def fmt(value, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def summarise_quality(rows: list[dict]) -> list[str]:
    """objects, parts, mean/min IoU with gt, mean part/gt volume, mean part/mesh volume, mean
    IoU with own mesh, objects within the target (|ratio - 1| <= 0.1 and IoU >= 0.9)."""
    if not rows:
        return ["0"] + ["-"] * 7
    mean = lambda key: (float(np.mean([r[key] for r in rows if r[key] is not None]))  # noqa: E731
                        if any(r[key] is not None for r in rows) else None)
    ok = [r for r in rows if r["volume_mesh"] is not None
          and abs(r["volume_mesh"] - 1) <= 0.1 and r["iou_mesh"] >= 0.9]
    measured = sum(r["volume_mesh"] is not None for r in rows)
    return [str(len(rows)), str(sum(r["parts"] for r in rows)), fmt(mean("iou_gt")),
            fmt(min(r["iou_gt"] for r in rows)), fmt(mean("volume_gt")),
            fmt(mean("volume_mesh"), 3), fmt(mean("iou_mesh"), 3), f"{len(ok)}/{measured}"]


def make_tables(results: dict) -> list[dict]:
    """Tables as {"title", "headers", "rows", "notes"} (strings), shared by rich and markdown,
    in the order of docs/benchmarks.md."""
    scenes = results["scenes"]
    return [timing_table(scenes), substage_table(scenes), model_table(results),
            naive_table(scenes), quality_table(scenes),
            *[curve_table(mode, c) for mode, c in results["curve"].items()],
            *([pixel_table(results["pixel_curve"])] if results.get("pixel_curve") else []),
            make_target_table(results)]


def _first_mode(scene: dict) -> dict:
    return next(iter(scene["modes"].values()))


def timing_table(scenes: list[dict]) -> dict:
    """Median stage seconds per scene and mode, warm rebuild and hull fallbacks."""
    rows = []
    for s in scenes:
        for mode, m in s["modes"].items():
            st = m["stages"]
            rows.append([s["scene"], mode, f"{s['gt_objects']}/{m['objects']}", str(len(m["runs"]))]
                        + [fmt(st.get(c)) for c in STAGE_COLUMNS]
                        + [fmt(m["warm_total"]), str(m["hull_fallbacks"])])
    return {"title": "Stage timings, seconds (median of the runs, fresh cache each)",
            "headers": ["scene", "mode", "gt/built", "runs"] + list(STAGE_COLUMNS)
            + ["warm total", "hull fallbacks"], "rows": rows}


def substage_table(scenes: list[dict]) -> dict:
    """Perception sub-stage seconds of each scene's first mode."""
    return {"title": "Perception sub-stages, seconds (first mode, median)",
            "headers": ["scene"] + list(SUB_STAGES),
            "rows": [[s["scene"]] + [fmt(_first_mode(s)["stages"].get(f"perception.{k}"), 3)
                                     for k in SUB_STAGES] for s in scenes]}


def model_table(results: dict) -> dict:
    """dreamup3d forward and perception seconds, or a note that no checkpoint was found."""
    rows = [[name, fmt(m["forward"], 3), fmt(m["perception"], 3)]
            for name, m in results["model"].items()]
    return {"title": "Model: dreamup3d backend, seconds (median)",
            "headers": ["scene", "forward", "perception total"], "rows": rows,
            "notes": [] if rows else [
                f"not measured: no checkpoint at {results['args']['checkpoint']}"]}


def naive_row(s: dict) -> list[str]:
    """One scene's naive-against-ours row ('>=' on lower bounds from timed-out objects)."""
    ours = _first_mode(s)["stages"]
    nv = s["naive"]["stages"]
    ours_geo = ours["meshing"] + ours["decomposition"] + ours["mass"] + ours["mjcf"]
    naive_geo = nv["meshing"] + nv["decomposition"] + nv["mjcf"]
    naive_total = ours["load"] + ours["perception"] + naive_geo
    bound = ">=" if s["naive"]["timed_out"] else ""
    cpu_ratio = nv["decomposition_cpu"] / max(ours["decomposition_cpu"], 1e-9)
    return [s["scene"], str(_first_mode(s)["objects"]), fmt(ours_geo), fmt(nv["meshing"]),
            fmt(nv["decomposition"]), fmt(nv["mjcf"]), bound + fmt(naive_geo),
            bound + fmt(naive_geo / ours_geo, 1), fmt(ours["decomposition_cpu"]),
            bound + fmt(nv["decomposition_cpu"]), bound + fmt(cpu_ratio, 1),
            fmt(ours["total"]), bound + fmt(naive_total),
            bound + fmt(naive_total / ours["total"], 1), str(s["naive"]["timed_out"])]


def naive_table(scenes: list[dict]) -> dict:
    """The naive pipeline's seconds against ours, on the scenes it ran on."""
    return {"title": "Naive pipeline (Poisson + default CoACD) against ours (first mode), "
                     "seconds", "headers": [
                         "scene", "objects", "ours geometry+mjcf", "naive meshing",
                         "naive CoACD", "naive mjcf", "naive geometry+mjcf", "ratio",
                         "ours CoACD CPU s", "naive CoACD CPU s", "CPU ratio",
                         "ours total", "naive total", "ratio total", "timed out"],
            "rows": [naive_row(s) for s in scenes if "naive" in s], "notes": [
                "naive total = our load + perception (the same perception result) + its "
                "geometry and MJCF; ours also validates and renders. '>=' marks a lower "
                "bound (an object hit --naive-timeout; its CPU seconds are left out of "
                "the CPU columns, so those are lower bounds too). CPU seconds count every "
                "process and thread, so they hold up under load better than wall time."]}


def quality_table(scenes: list[dict]) -> dict:
    """summarise_quality per scene: each of our modes, then the naive pipeline."""
    rows = []
    for s in scenes:
        rows += [[s["scene"], f"ours {mode}"] + summarise_quality(m["quality"])
                 for mode, m in s["modes"].items()]
        if "naive" in s:
            rows.append([s["scene"], "naive"] + summarise_quality(s["naive"]["quality"]))
    return {"title": "Quality of the collision geometry", "headers": [
        "scene", "pipeline", "objects", "parts", "IoU gt mean", "IoU gt min", "vol/gt",
        "vol/mesh", "IoU mesh", "in target"], "rows": rows, "notes": [
        "IoU gt: volume IoU of the union of parts with the gt mesh; vol/gt: part volume / gt "
        "volume; vol/mesh (hull excess) and IoU mesh: against the pipeline's own mesh (only "
        "watertight ones; a cropped Poisson surface usually is not); in target: |vol/mesh - 1| "
        "<= 0.1 and IoU mesh >= 0.9."]}


def fit_note(fit: dict | None) -> str:
    """One sentence on fit_growth's result."""
    if not fit:
        return "no fit: fewer than two different object counts were built."
    verdict = "linear or better" if fit["time_ratio"] <= fit["object_ratio"] else "WORSE than linear"
    return (f"fit t = {fit['intercept_s']:.2f} + {fit['slope_s_per_object']:.2f} n s; "
            f"log-log exponent {fit['exponent']:.2f}; t(max)/t(min) = "
            f"{fit['time_ratio']:.1f} for {fit['object_ratio']:.0f}x the objects ({verdict}).")


def curve_table(mode: str, curve: dict) -> dict:
    """The objects curve of one mode, one row per object count."""
    rows = [[str(p["requested"]), str(p["gt_objects"]), str(p["objects"]), str(p["runs"]),
             fmt(p["stages"]["perception"]), fmt(p["stages"]["meshing"]),
             fmt(p["stages"]["decomposition"]), fmt(p["stages"]["total"]),
             fmt(p["stages"]["total"] / max(p["objects"], 1)), str(p["hull_fallbacks"])]
            for p in curve["points"]]
    return {"title": f"Objects curve, {mode} mode, seconds (median of the runs)",
            "headers": ["k asked", "gt objects", "built", "runs", "perception", "meshing",
                        "decomposition", "total", "per object", "hull fallbacks"],
            "rows": rows, "notes": [fit_note(curve["fit"])]}


def pixel_table(pixels: dict) -> dict:
    """The pixel curve: one row per image size."""
    rows = [[f"{p['width']}x{p['height']}", fmt(p["megapixels"], 2), str(p["objects"]),
             fmt(p["stages"]["perception"]), fmt(p["stages"]["decomposition"]),
             fmt(p["stages"]["total"])] for p in pixels["points"]]
    note = (f"line: {pixels['intercept_s']:.2f} s + {pixels['slope_s_per_megapixel']:.2f} s "
            f"per megapixel; time ratio {pixels['time_ratio']:.2f} for "
            f"{pixels['pixel_ratio']:.2f}x the pixels")
    return {"title": f"Pixel curve, {pixels['mode']} mode, seconds (median of the runs)",
            "headers": ["image", "megapixels", "built", "perception", "decomposition", "total"],
            "rows": rows, "notes": [note]}


def make_target_table(results: dict) -> dict:
    """The issue's targets (2 cores, 640x480, 5 objects) against what was measured."""
    five = [(s["scene"], s["modes"]) for s in results["scenes"]
            if any(m["objects"] == 5 for m in s["modes"].values())]
    rows = []
    # issue 16's limits are for the whole command (start-up included: compare_builds.py);
    # these totals are the library call, so meeting them here is necessary, not sufficient
    for mode, limit in (("default", 3.0), ("fast", 1.5)):
        totals = [(n, m[mode]["stages"]["total"]) for n, m in five if mode in m]
        rows.append([f"{mode} build (library call), 5 objects <= {limit:.1f} s",
                     ", ".join(f"{n} {t:.1f} s" for n, t in totals) or "-",
                     ("yes" if all(t <= limit for _, t in totals) else "no") if totals else "-"])
    quality = [r for s in results["scenes"] for r in s["modes"].get("default", {}).get("quality", [])
               if r["volume_mesh"] is not None]
    ok = [r for r in quality if abs(r["volume_mesh"] - 1) <= 0.1 and r["iou_mesh"] >= 0.9]
    rows.append(["decomposition: vol within 10 %, IoU >= 0.9 (default)",
                 f"{len(ok)}/{len(quality)} objects", "yes" if quality and len(ok) == len(quality)
                 else "no"])
    forwards = [m["forward"] for m in results["model"].values()]
    rows.append(["model forward < 1 s", f"max {max(forwards):.2f} s" if forwards else
                 "not measured (no checkpoint)",
                 ("yes" if max(forwards) < 1 else "no") if forwards else "-"])
    for mode, c in results["curve"].items():
        f = c["fit"]
        if f is None:
            rows.append([f"linear growth ({mode})", "no fit (one object count)", "-"])
            continue
        rows.append([f"linear growth ({mode})", f"t ratio {f['time_ratio']:.1f} for "
                     f"{f['object_ratio']:.0f}x objects, exponent {f['exponent']:.2f}",
                     "yes" if f["time_ratio"] <= f["object_ratio"] else "no"])
    pixels = results.get("pixel_curve")
    if pixels:
        rows.append([f"linear in pixels ({pixels['mode']})",
                     f"t ratio {pixels['time_ratio']:.2f} for {pixels['pixel_ratio']:.2f}x "
                     "the pixels", "yes" if pixels["time_ratio"] <= pixels["pixel_ratio"]
                     else "no"])
    return {"title": "Targets", "headers": ["target", "measured", "met"], "rows": rows}


def print_tables(tables: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table
    console = Console()
    for t in tables:
        table = Table(title=t["title"], title_justify="left")
        for h in t["headers"]:
            table.add_column(h, overflow="fold")
        for row in t["rows"]:
            table.add_row(*row)
        console.print(table)
        for note in t.get("notes", []):
            console.print(f"  {note}", style="dim")


def render_markdown(results: dict, tables: list[dict]) -> str:
    """docs/benchmarks.md: command, machine, load, every table; no timestamps."""
    m = results["machine"]
    load0, load1 = results["load_start"], results["load_end"]
    lines = ["# Benchmarks (generated by benchmarks/run.py; see benchmarks/README.md)", "",
             "Reproduce with:", "", f"    {results['command']}", "",
             f"- Machine: {m['nproc']} CPU cores, {m['cpu']}; Python {m['python']}; "
             + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
             f"- OMP_NUM_THREADS: {m['omp_num_threads']}; MUJOCO_GL: "
             f"{os.environ.get('MUJOCO_GL')}",
             f"- Code: git {m['git']}" + (f" plus uncommitted changes in {', '.join(m['dirty'])}"
                                          if m["dirty"] else ""),
             f"- Load average (1, 5, 15 min) at start {', '.join(f'{v:.2f}' for v in load0)}; "
             f"at end {', '.join(f'{v:.2f}' for v in load1)}"]
    if max(load0[0], load1[0]) > LOAD_WARNING:
        lines.append(f"- **The 1-minute load was above {LOAD_WARNING} on {m['nproc']} cores: "
                     "other jobs shared the CPUs, so every time below is pessimistic.**")
    for t in tables:
        lines += ["", f"## {t['title']}", ""]
        if t["rows"]:
            lines.append("| " + " | ".join(t["headers"]) + " |")
            lines.append("|" + "---|" * len(t["headers"]))
            lines += ["| " + " | ".join(r) + " |" for r in t["rows"]]
        lines += [""] * bool(t["rows"]) + [f"{n}" for n in t.get("notes", [])]
    return "\n".join(lines).rstrip() + "\n"

"""OUT/batch.json and OUT/batch.csv: one record per capture, sorted by name.

Both are written atomically (a reader sees the previous file or the new one) with a fixed
column order, plain formatting and no timestamps or absolute paths; only `time_s`,
`peak_rss_mib` and the summary's wall time change between two runs of the same batch.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

from real2sim.io.atomic import atomic_write_bytes
from real2sim.io.json_format import format_json

RECORD_FIELDS = ("name", "status", "objects", "validation", "time_s", "error", "exit_code",
                 "peak_rss_mib")
STATUSES = ("ok", "failed", "skipped")
BATCH_FORMAT = "real2sim-batch"
BATCH_VERSION = 1


def summarise(records: list[dict], *, total: int, wall_s: float, interrupted: bool,
              backend: str, workers: int) -> dict:
    """Counts per status, the captures not reached (an interruption) and the throughput of
    the captures built in this run."""
    counts = {status: sum(r["status"] == status for r in records) for status in STATUSES}
    built = counts["ok"] + counts["failed"]
    return {
        "total": total, **counts, "not_run": total - len(records), "interrupted": interrupted,
        "backend": backend, "workers": workers, "wall_s": round(wall_s, 2),
        "captures_per_minute": round(60.0 * built / wall_s, 2) if built and wall_s > 0 else None,
    }


def _csv_cell(value) -> str:
    return "" if value is None else str(value)


def records_csv(records: list[dict]) -> str:
    """batch.csv's text: a header and one row per record, sorted by name."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(RECORD_FIELDS)
    for record in sorted(records, key=lambda r: r["name"]):
        writer.writerow([_csv_cell(record[field]) for field in RECORD_FIELDS])
    return buffer.getvalue()


def write_batch_records(out_root: Path, records: list[dict], summary: dict) -> None:
    """Write OUT/batch.json ({format, version, summary, captures}) and OUT/batch.csv."""
    ordered = [{field: record[field] for field in RECORD_FIELDS}
               for record in sorted(records, key=lambda r: r["name"])]
    document = {"format": BATCH_FORMAT, "version": BATCH_VERSION, "summary": summary,
                "captures": ordered}
    atomic_write_bytes(Path(out_root) / "batch.json", format_json(document).encode())
    atomic_write_bytes(Path(out_root) / "batch.csv", records_csv(ordered).encode())

"""Print the Markdown compare tables of saved `real2sim eval --out` files, one table set for
all of them (the tables of docs/results.md):

    .venv/bin/python scripts/results_tables.py docs/eval/heldout_geometric.json \
        docs/eval/heldout_dreamup3d.json docs/eval/heldout_dreamup3d_fractions.json

With --groups BACKEND: one file's tables with a row per layout and per object split
(seen / held-out objects) for that backend (the per-layout tables of docs/results.md):

    .venv/bin/python scripts/results_tables.py --groups geometric docs/eval/layouts_geometric.json
"""
import sys

from real2sim.eval.groups import group_result
from real2sim.eval.report import format_markdown_table, read_eval_json

if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--groups"]:
        backend, path = args[1], args[2]
        print(format_markdown_table(group_result(read_eval_json(path), backend),
                                    row_header="Scenes (n)"))
    else:
        print(format_markdown_table([read_eval_json(path) for path in args]))

"""Print the Markdown compare tables of saved `real2sim eval --out` files, one table set for
all of them (the tables of docs/results.md):

    .venv/bin/python scripts/results_tables.py docs/eval/heldout_geometric.json \
        docs/eval/heldout_dreamup3d.json docs/eval/heldout_dreamup3d_fractions.json
"""
import sys

from real2sim.eval.report import format_markdown_table, read_eval_json

if __name__ == "__main__":
    print(format_markdown_table([read_eval_json(path) for path in sys.argv[1:]]))

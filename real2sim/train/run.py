"""`python -m real2sim.train.run DATA --config configs/small_cpu.toml --out runs/small`
(training without the typer CLI), or `--export SRC DST` to write an optimizer-free asset."""
from __future__ import annotations

import argparse
import sys

from real2sim.errors import Real2SimError


class PlainConsole:
    def print(self, text: str) -> None:
        print(text, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m real2sim.train.run")
    parser.add_argument("data", nargs="?", help="data set folder made by `real2sim synth`")
    parser.add_argument("--config", default=None, help="training TOML")
    parser.add_argument("--out", default="runs/dreamup3d", help="checkpoint folder")
    parser.add_argument("--no-resume", action="store_true", help="start from scratch")
    parser.add_argument("--export", nargs=2, metavar=("SRC", "DST"),
                        help="copy a checkpoint without optimizer state and exit")
    args = parser.parse_args(argv)
    try:
        if args.export:
            from real2sim.train.checkpoint import export_checkpoint
            print(export_checkpoint(*args.export))
            return 0
        if not args.data:
            parser.error("DATA is required unless --export is given")
        from real2sim.train.cli_support import run_training
        run_training(args.data, args.config, args.out, resume=not args.no_resume,
                     console=PlainConsole())
    except Real2SimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())

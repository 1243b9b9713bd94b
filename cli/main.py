"""The typer app (filled in by the CLI work)."""
import typer

app = typer.Typer(add_completion=False, no_args_is_help=True)


def run() -> None:
    app()

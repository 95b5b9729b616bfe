"""The installed ``laneintent`` command."""

from __future__ import annotations

import typer

from laneintent import __version__

app = typer.Typer(add_completion=False, help="Lane-change intention prediction on highways.")


@app.callback(invoke_without_command=True)
def main(version: bool = typer.Option(False, "--version", help="Print the version.")) -> None:
    if version:
        typer.echo(__version__)

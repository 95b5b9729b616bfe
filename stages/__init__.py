"""DVC stages: one Typer command per ``dvc.yaml`` stage, ``python -m stages.<name>``."""

"""Sweeps: one config over a grid × seeds, on this machine, a Slurm cluster or a Ray cluster
(``python -m decomarl sweep``; ``decomarl.studies.experiment`` runs recipes through the same code)."""
from .cli import main
from .runs import RunSpec, SweepError, expand, log_path, parse_grid

__all__ = ["RunSpec", "SweepError", "expand", "log_path", "main", "parse_grid"]

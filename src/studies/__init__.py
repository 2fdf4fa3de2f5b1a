"""Tools for studies over many runs: sweeps (local, Slurm, Ray), experiment recipes, summaries,
plots, policy GIFs, the random-policy baseline and the partition table. Each is a command:
``python -m decomarl <tool>`` (``decomarl/__main__.py`` lists them)."""

"""``python -m decomarl <tool> [args]``: the tools for studies and config. ``python src/main.py``
trains one run; ``python -m decomarl <tool> --help`` describes each tool."""
from __future__ import annotations

import runpy
import sys

TOOLS = {
    "sweep": ("decomarl.studies.sweep", "one config over a grid x seeds: local, Slurm or Ray"),
    "experiment": ("decomarl.studies.experiment", "run a study from its recipe (experiments/<name>.yaml)"),
    "summarise": ("decomarl.studies.summarise", "a table of runs: final, best and last-5 test returns"),
    "plot": ("decomarl.studies.plot", "learning curves of runs, mean and spread over seeds"),
    "render": ("decomarl.studies.render", "a GIF of a run's learned policy"),
    "random_policy": ("decomarl.studies.random_policy", "test returns of a uniform random policy"),
    "partition_table": ("decomarl.studies.partition_table", "the agents partition=auto gives per MuJoCo robot"),
    "config_tables": ("decomarl.config.tables", "regenerate (--write) or check the key tables of docs/config.md"),
}


def usage() -> str:
    width = max(map(len, TOOLS))
    return "usage: python -m decomarl <tool> [args]\n\ntools:\n" + "\n".join(
        f"  {name:<{width}}  {about}" for name, (_, about) in TOOLS.items())


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(usage())
        sys.exit(0 if len(sys.argv) >= 2 else 2)
    tool = sys.argv[1]
    if tool not in TOOLS:
        print(f"decomarl: error: unknown tool '{tool}' (one of {', '.join(TOOLS)})", file=sys.stderr)
        sys.exit(2)
    sys.argv = [f"python -m decomarl {tool}", *sys.argv[2:]]
    runpy.run_module(TOOLS[tool][0], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()

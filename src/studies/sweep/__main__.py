"""``python -m decomarl sweep``: see ``decomarl.studies.sweep.cli``."""
import sys

from .cli import main

sys.exit(main())

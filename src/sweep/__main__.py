"""``python -m decomarl.sweep``: see ``decomarl.sweep.cli``."""
import sys

from .cli import main

sys.exit(main())

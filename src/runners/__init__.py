"""Runners; importing this package registers them."""
from . import episode_runner, parallel_runner  # noqa: F401

"""Runners; importing this package registers them."""
from . import episode_runner  # noqa: F401

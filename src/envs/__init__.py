"""Environment adapters; importing this package registers them."""
from . import mamujoco, pistonball  # noqa: F401

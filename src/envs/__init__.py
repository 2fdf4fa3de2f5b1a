"""Environment adapters; importing this package registers them."""
from . import pistonball  # noqa: F401

"""Controllers; importing this package registers them."""
from . import discrete  # noqa: F401

"""Controllers; importing this package registers them."""
from . import continuous, discrete  # noqa: F401

"""Controllers; importing this package registers them."""
from . import continuous, discrete, dqn  # noqa: F401
from . import gumbel  # noqa: F401,E402

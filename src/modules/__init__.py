"""Networks; importing this package registers agents, mixers and critics."""
from .agents import rnn_agent  # noqa: F401
from .mixers import qmix, vdn  # noqa: F401

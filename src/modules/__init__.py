"""Networks; importing this package registers agents, actors, mixers and critics."""
from .actors import mlp_actor  # noqa: F401
from .agents import mlp_q, rnn_agent, transformer_agent  # noqa: F401
from .critics import agent_critic, central_critic  # noqa: F401
from .mixers import qmix, transformer_mixer, vdn  # noqa: F401

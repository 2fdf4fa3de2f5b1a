"""Environment adapters; importing this package registers them."""
from . import mamujoco, pistonball  # noqa: F401
from . import gym_split, pettingzoo_env  # noqa: F401
from . import ant_direction  # noqa: F401

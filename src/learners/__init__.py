"""Learners; importing this package registers them."""
from . import dqn, facmac, iql_continuous, jad3, maddpg, q_learner, td3  # noqa: F401
from . import maddpg_discrete  # noqa: F401

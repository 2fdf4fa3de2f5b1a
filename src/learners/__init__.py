"""Learners; importing this package registers them."""
from . import facmac, iql_continuous, jad3, maddpg, q_learner, td3  # noqa: F401

"""Learners; importing this package registers them."""
from . import q_learner  # noqa: F401

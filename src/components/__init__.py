"""Replay buffers and action selection; importing registers the buffers."""
from . import episode_buffer, transition_buffer  # noqa: F401

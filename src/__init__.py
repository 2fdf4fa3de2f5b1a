"""DecoMARL: cooperative MARL for tasks whose big action is split among agents."""

__version__ = "0.1.0"

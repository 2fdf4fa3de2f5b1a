"""One small registry type and the project's registries.

A component is registered by name, with a decorator or a call::

    @learners.register("my_learner")
    class MyLearner: ...

    mixers.register("my_mixer", MyMixer)

A user's own package registers components the same way; naming the module in the
config key ``plugins`` (or exposing it in the ``decomarl.plugins`` entry-point group)
imports it before any component is looked up.
"""
from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any, Iterable


class RegistryError(KeyError):
    """An unknown or duplicate component name."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it a plain line
        return str(self.args[0])


class Registry:
    """A name -> component map for one kind of component."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, Any] = {}

    def register(self, name: str, obj: Any = None) -> Any:
        """Register ``obj`` under ``name``; without ``obj``, return a decorator."""
        if obj is None:
            def decorator(o: Any) -> Any:
                self.register(name, o)
                return o
            return decorator
        if name in self._items and self._items[name] is not obj:
            raise RegistryError(f"{self.kind} '{name}' is already registered by {self._items[name]!r}")
        self._items[name] = obj
        return obj

    def get(self, name: str) -> Any:
        if name not in self._items:
            raise RegistryError(
                f"unknown {self.kind} '{name}'; available: {', '.join(sorted(self._items)) or '(none)'}")
        return self._items[name]

    def __contains__(self, name: str) -> bool:
        return name in self._items

    def names(self) -> list[str]:
        return sorted(self._items)


envs = Registry("env")
agents = Registry("agent")
mixers = Registry("mixer")
critics = Registry("critic")
learners = Registry("learner")
controllers = Registry("controller")
runners = Registry("runner")
buffers = Registry("buffer")

ENTRY_POINT_GROUP = "decomarl.plugins"
_BUILTIN_PACKAGES = ("envs", "modules", "components", "controllers", "runners", "learners")


def load_components(plugins: Iterable[str] = ()) -> None:
    """Import the built-in components, entry-point plugins and the named plugin modules."""
    for pkg in _BUILTIN_PACKAGES:
        importlib.import_module(f"{__package__}.{pkg}")
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        ep.load()
    if isinstance(plugins, str):  # `with plugins=my_pkg` (the config check lets a list key hold one name)
        plugins = [plugins]
    for module in plugins:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise RegistryError(f"plugins: cannot import '{module}': {e}") from e

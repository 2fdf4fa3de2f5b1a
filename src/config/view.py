"""A read-only view of the merged run config: attribute access, no rewriting."""
from __future__ import annotations

from typing import Any, Iterator, Mapping


class FrozenConfig(Mapping[str, Any]):
    """Nested mapping with attribute access; assigning raises ``TypeError``."""

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, Any]) -> None:
        object.__setattr__(self, "_data", {k: _freeze(v) for k, v in data.items()})

    def __getattr__(self, name: str) -> Any:
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"config has no key '{name}'") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise TypeError(f"config is read-only (tried to set '{name}')")

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def to_dict(self) -> dict[str, Any]:
        return {k: _thaw(v) for k, v in self._data.items()}

    def __repr__(self) -> str:
        return f"FrozenConfig({self.to_dict()!r})"

    def __reduce__(self) -> tuple:  # copy/deepcopy/pickle rebuild it from plain data
        return (FrozenConfig, (self.to_dict(),))


def _freeze(v: Any) -> Any:
    if isinstance(v, Mapping):
        return FrozenConfig(v)
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v: Any) -> Any:
    if isinstance(v, FrozenConfig):
        return v.to_dict()
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v

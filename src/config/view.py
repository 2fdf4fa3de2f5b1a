"""A read-only view of the merged run config: attribute access, no rewriting."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Callable, Iterator, Mapping

_on_read: Callable[[str], None] | None = None  # record_reads' hook, off by default


class FrozenConfig(Mapping[str, Any]):
    """Nested mapping with attribute access; assigning raises ``TypeError``."""

    __slots__ = ("_data", "_top")

    def __init__(self, data: Mapping[str, Any], _top: bool = True) -> None:
        object.__setattr__(self, "_data", {k: _freeze(v) for k, v in data.items()})
        object.__setattr__(self, "_top", _top)

    def __getattr__(self, name: str) -> Any:
        if _on_read is not None and self._top:
            _on_read(name)
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"config has no key '{name}'") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise TypeError(f"config is read-only (tried to set '{name}')")

    def __getitem__(self, key: str) -> Any:
        if _on_read is not None and self._top:
            _on_read(key)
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


@contextmanager
def record_reads(hook: Callable[[str], None]) -> Iterator[None]:
    """Call ``hook(key)`` on every read of a top-level key of any run config (attribute, item,
    ``get`` or ``in``) while the block runs: the test that each component declares what it reads."""
    global _on_read
    previous, _on_read = _on_read, hook
    try:
        yield
    finally:
        _on_read = previous


def _freeze(v: Any) -> Any:
    if isinstance(v, Mapping):
        return FrozenConfig(v, _top=False)
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v: Any) -> Any:
    if isinstance(v, FrozenConfig):
        return v.to_dict()
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v

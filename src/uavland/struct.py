"""Frozen dataclasses that are JAX pytrees (the Brax/Gymnax state pattern).

A ``@pytree_dataclass`` class is an immutable record whose fields are pytree leaves, so one
definition serves a single vehicle, a batch under ``jax.vmap`` and a ``jax.jit``-compiled loop.
Fields named in ``static`` are compile-time constants (part of the treedef, hashed by ``jit``):
use them for anything that decides array shapes or loop lengths.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

import jax

T = TypeVar("T")


def pytree_dataclass(cls: type[T] | None = None, *, static: tuple[str, ...] = ()) -> Any:
    """Make ``cls`` a frozen dataclass registered as a JAX pytree."""

    def wrap(klass: type[T]) -> type[T]:
        klass = dataclasses.dataclass(frozen=True)(klass)
        names = [f.name for f in dataclasses.fields(klass)]
        unknown = set(static) - set(names)
        if unknown:
            raise TypeError(f"static fields {sorted(unknown)} are not fields of {klass.__name__}")
        data = [n for n in names if n not in static]
        return jax.tree_util.register_dataclass(klass, data_fields=data, meta_fields=list(static))

    return wrap if cls is None else wrap(cls)


def replace(obj: T, **changes: Any) -> T:
    """``dataclasses.replace`` that names the valid fields when a key is wrong."""
    valid = {f.name for f in dataclasses.fields(obj)}
    wrong = sorted(set(changes) - valid)
    if wrong:
        raise KeyError(f"unknown field(s) {wrong} for {type(obj).__name__}; valid: {sorted(valid)}")
    return dataclasses.replace(obj, **changes)


def from_mapping(cls: Callable[..., T], values: dict[str, Any], what: str) -> T:
    """Build ``cls(**values)``, rejecting unknown keys with the list of valid ones."""
    valid = {f.name for f in dataclasses.fields(cls)}
    wrong = sorted(set(values) - valid)
    if wrong:
        raise KeyError(f"unknown {what} key(s) {wrong}; valid keys: {sorted(valid)}")
    return cls(**values)

"""What a :class:`~redres.model.symbolic.model.Model` keeps and how it is saved: the memo of what solvers
build on it, pickling, and :meth:`~StoredModel.export` / :meth:`~StoredModel.restore` of a saved
model whose Functions load on first use."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from functools import cached_property
from typing import Any, TypeVar

import casadi as ca

__all__ = ["StoredModel"]

_M = TypeVar("_M", bound="StoredModel")


class StoredModel:
    """The memo, pickling and export/restore of a model (the base of
    :class:`~redres.model.symbolic.model.Model`)."""

    N: int
    _memo: dict
    _memo_lock: threading.RLock
    #: A restored model's memo keys whose loader has not run yet (set by :meth:`restore` only).
    _deferred: set

    def memo(self, key, build: Callable[[], Any]) -> Any:
        """What ``build()`` returns, built once per ``key`` and kept with this model.

        The solvers keep what they build on the model here (e.g. one NLP per option set), so
        that every problem sharing the model shares it too.
        """
        with self._memo_lock:
            if key not in self._memo:
                self._memo[key] = build()
            elif key in self.__dict__.get("_deferred", ()):  # a restored model's loader
                self._memo[key] = self._memo[key]()
                self._deferred.discard(key)
            return self._memo[key]

    def numeric(self, key, build: Callable[[], Any]) -> Any:
        """The Function kept under ``key`` (:meth:`memo`, built by ``build`` if not yet), or
        its compiled copy when a cache entry holds one (kept under ``("compiled", *key)`` by
        :meth:`restore`): for evaluating on numbers only, as compiled code has no derivatives."""
        with self._memo_lock:
            if ("compiled", *key) in self._memo:
                return self.memo(("compiled", *key), build)
        return self.memo(key, build)

    def __getstate__(self) -> dict:
        """Pickle without what solvers built on the model (NLP solvers are rebuilt where needed)."""
        for name in list(self.__dict__.get("_loaders", ())):
            getattr(self, name)  # a restored model's Functions, loaded
        state = {k: v for k, v in self.__dict__.items() if k not in ("_loaders", "_deferred", "_memo_lock")}
        state["_memo"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        """Unpickle: the state, with a fresh memo lock."""
        self.__dict__.update(state)
        self._memo_lock = threading.RLock()  # re-entrant: a build may memo its parts

    def export(self) -> tuple[dict[str, ca.Function], dict[tuple, ca.Function], dict[str, Any]]:
        """What a saved model is made of (see :meth:`restore`).

        Returns:
            ``(functions, memo, values)``: the Functions built with the model, by attribute name
            (those built on first use are left out: a restored model builds them from these);
            the Functions kept with :meth:`memo` so far (samplers, measures), by key; and the
            model's other fields (sizes, grid, the null directions).
        """
        later = {k for k, v in vars(type(self)).items() if isinstance(v, cached_property)}
        state = self.__getstate__()
        functions = {k: v for k, v in state.items() if isinstance(v, ca.Function) and k not in later}
        values = {k: v for k, v in state.items() if k not in functions and k not in later and k != "_memo"}
        memo = {k: v for k, v in self._memo.items() if isinstance(v, ca.Function)}
        return functions, memo, values

    @classmethod
    def restore(
        cls: type[_M],
        functions: Mapping[str, Callable[[], ca.Function]],
        memo: Mapping[tuple, Callable[[], ca.Function]],
        values: Mapping[str, Any],
        rollout_step: ca.Function | None = None,
    ) -> _M:
        """The model that :meth:`export` described, built from loaders (nothing symbolic is built).

        Args:
            functions: Per attribute name, a loader returning the Function (called on first use).
            memo: Per :meth:`memo` key, a loader of a kept Function (called on first use).
            values: The model's other fields.
            rollout_step: A Function with ``step``'s inputs and outputs (e.g. compiled code of
                it) that :meth:`rollout` integrates with; default ``step`` itself.
        """
        model = cls.__new__(cls)
        model.__setstate__(
            dict(values) | {"_memo": dict(memo), "_loaders": dict(functions), "restored": True}
        )
        model._deferred = set(memo)
        if rollout_step is not None:
            model.__dict__["_rollout"] = rollout_step.mapaccum("rollout", model.N, 2)
        return model

    def __getattr__(self, name: str) -> Any:
        """A Function of a restored model, loaded on first use."""
        loaders = self.__dict__.get("_loaders")
        if not loaders or name not in loaders:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        with self._memo_lock:
            if name not in self.__dict__:
                self.__dict__[name] = loaders[name]()
        return self.__dict__[name]

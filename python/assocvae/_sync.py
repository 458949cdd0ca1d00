"""The lock that lets one model serve many readers, or be trained, but not both at once."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["ModelLock"]


class ModelLock:
    """Readers (inference, CEM completion) share the model; training has it alone.

    ``with lock.reading():`` is refused with ``RuntimeError`` while training runs (a reader
    would see weights changing under it); ``with lock.training():`` waits for the readers
    already inside to leave and refuses a second trainer. Every model of the package
    exposes one as ``model.lock``; code that runs a model from several threads (the web
    app, :func:`assocvae.cem.complete_batch`) reads under it.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition(threading.Lock())  # not re-entrant: cheaper
        self._readers = 0
        self._training = False

    @property
    def readers(self) -> int:
        """How many readers are inside now."""
        with self._cond:
            return self._readers

    @property
    def training_now(self) -> bool:
        """True while a trainer holds the model."""
        with self._cond:
            return self._training

    def reading(self) -> _Reading:
        """Share the model with other readers; refused while it is being trained."""
        return _Reading(self)

    @contextmanager
    def training(self) -> Iterator[None]:
        """Hold the model alone: wait for the readers inside to finish, refuse a second trainer."""
        with self._cond:
            if self._training:
                raise RuntimeError("fit is already running on this model")
            self._training = True
            self._cond.wait_for(lambda: self._readers == 0)
        try:
            yield
        finally:
            with self._cond:
                self._training = False
                self._cond.notify_all()


class _Reading:
    """``with lock.reading():`` (a plain class, not a generator: a one-image call pays for it)."""

    __slots__ = ("_lock",)

    def __init__(self, lock: ModelLock) -> None:
        self._lock = lock

    def __enter__(self) -> None:
        lock = self._lock
        with lock._cond:
            if lock._training:
                raise RuntimeError("the model is being trained (fit is running); call it after fit returns")
            lock._readers += 1

    def __exit__(self, *exc: object) -> None:
        lock = self._lock
        with lock._cond:
            lock._readers -= 1
            if lock._readers == 0:
                lock._cond.notify_all()  # a trainer may wait for the last reader

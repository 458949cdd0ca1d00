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
        self._cond = threading.Condition()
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

    @contextmanager
    def reading(self) -> Iterator[None]:
        """Share the model with other readers; refused while it is being trained."""
        with self._cond:
            if self._training:
                raise RuntimeError("the model is being trained (fit is running); call it after fit returns")
            self._readers += 1
        try:
            yield
        finally:
            with self._cond:
                self._readers -= 1
                self._cond.notify_all()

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

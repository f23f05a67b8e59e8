"""Run by each worker of a LocalCluster as it starts (dask's ``distributed.worker.preload``):
the worker dies with the gbtest process that started it, from its first moment on."""

from __future__ import annotations

from gbtest.session.executors import die_with_parent


def dask_setup(worker: object) -> None:
    die_with_parent()

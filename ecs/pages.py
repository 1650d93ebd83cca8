"""Ordinary memory pages for the arrays a world allocates while it builds or changes.

numpy asks the kernel for transparent huge pages (``madvise(MADV_HUGEPAGE)``) on every array of
4 MB and more. Where the kernel honours that (``/sys/kernel/mm/transparent_hugepage/enabled``
set to ``madvise``, the common default), the first write to each 2 MB page faults, zeroes the
whole page and may compact memory to find one: on the 2-core VM motes is measured on, that
made building a 1,000,000-particle world and its first step several times slower than on 4 KB
pages (docs/speed.md has the figures). The kernels stream over the columns, so huge pages buy
them nothing measurable here.

:class:`small_pages` turns numpy's request off for a block and restores it after, so only the
arrays a world makes inside it are affected, never the caller's: the blocks that grow the
store's columns, the id table and the model tables, a compaction, a large bulk spawn's
columns, and the wiring of the model (the integrator's scratch). Where numpy has no such
switch the block changes nothing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

_switch: Callable[[bool], bool] | None = getattr(
    getattr(getattr(np, "_core", None), "multiarray", None), "_set_madvise_hugepage", None
)


class small_pages:  # noqa: N801  (used as a context manager, like a function)
    """``with small_pages(): ...``: numpy allocates without asking for huge pages inside.

    Re-entrant: an inner block restores what the outer one set.
    """

    __slots__ = ("_before",)

    def __enter__(self) -> None:
        self._before = _switch(False) if _switch is not None else False

    def __exit__(self, *exc: object) -> None:
        if _switch is not None:
            _switch(self._before)

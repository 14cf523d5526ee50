"""One attribute lookup per individual in pymoo's ``Population.get`` (same values, less time).

pymoo 0.6's :meth:`pymoo.core.population.Population.get` asks every
individual ``Individual.get(key)``, which calls ``hasattr`` and then
``getattr``: a computed property (``CV``, ``FEAS``) is evaluated twice and
every plain attribute is looked up twice, through two Python calls per
individual and key.  At population 100 this is about half of NSGA-II's own
time per generation.

:func:`fast_get` returns exactly what the original returns (``hasattr`` is
``getattr`` that catches :class:`AttributeError`, so one ``getattr`` with the
same fallback to ``Individual.data`` and then ``None`` is the same lookup),
and :func:`fast_population_access` installs it on the class for the duration
of a block (re-entrant, thread-safe, restored on exit), so nothing outside a
railopt run is touched.  Any call with keyword arguments goes to the original.
"""
from __future__ import annotations

import contextlib
import threading

import numpy as np
from pymoo.core.population import Population

__all__ = ["fast_get", "fast_population_access"]

_ORIGINAL_GET = Population.get
_LOCK = threading.Lock()
_DEPTH = 0


def fast_get(self, *args, to_numpy: bool = True, **kwargs):
    """``Population.get`` with one ``getattr`` per individual and key (values identical to pymoo's)."""
    if kwargs:
        return _ORIGINAL_GET(self, *args, to_numpy=to_numpy, **kwargs)
    individuals = [self[i] for i in range(len(self))]
    res = []
    for key in args:
        vals = []
        for ind in individuals:
            try:
                vals.append(getattr(ind, key))
            except AttributeError:
                vals.append(ind.data.get(key))
        res.append(np.array(vals) if to_numpy else vals)
    return res[0] if len(args) == 1 else tuple(res)


@contextlib.contextmanager
def fast_population_access():
    """Within the block, ``Population.get`` is :func:`fast_get` (nested blocks and threads share it)."""
    global _DEPTH
    with _LOCK:
        if _DEPTH == 0:
            Population.get = fast_get
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0:
                Population.get = _ORIGINAL_GET

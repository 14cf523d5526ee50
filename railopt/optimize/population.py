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

__all__ = ["fast_get", "fast_population_access", "SURVIVAL_DATA", "individuals"]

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


#: the survival data pymoo's NSGA-II keeps in ``Individual.data`` (NaN in arrays where unset)
SURVIVAL_DATA = ("rank", "crowding", "n_gen", "n_iter")


def individuals(X: np.ndarray, F: np.ndarray, G: np.ndarray, H: np.ndarray, CV: np.ndarray,
                data: dict[str, np.ndarray]) -> Population:
    """The ``Population`` pymoo would hold for these arrays: ``X``, ``F``, ``G``, ``H`` and ``CV`` (one
    row per individual, copied), ``F, G, H`` marked evaluated, and the survival data of ``data`` where
    it is not NaN (``crowding`` a float, the others integers)."""
    pop = Population.new("X", X)
    for i, ind in enumerate(pop):
        ind.F, ind.G, ind.H, ind.CV = F[i].copy(), G[i].copy(), H[i].copy(), CV[i].copy()
        ind.evaluated.update(("F", "G", "H"))
        for k, a in data.items():
            if not np.isnan(a[i]):
                ind.data[k] = float(a[i]) if k == "crowding" else int(a[i])
    return pop

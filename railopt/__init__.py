"""railopt: multiobjective design of railway secondary suspensions with inerters and active control."""
import os as _os

# The evaluator works on many small matrices (n ~ 30): multithreaded BLAS only adds
# synchronisation cost there (measured: a 22x22 expm 0.05 ms on one thread, 12.7 ms on
# two under load).  Parallelism comes from the batch instead.  Set before numpy loads;
# a user who imported numpy first keeps their own setting.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"


def one_blas_thread():
    """Context in which every loaded BLAS library runs on one thread (threadpoolctl), whatever was imported first.

    The environment setting above only reaches a BLAS loaded after railopt; a
    session that imported SciPy first keeps SciPy's OpenBLAS on every core, and
    the criterion refinement (SLSQP) then lands on other digits: refined picks
    1e-7 apart in the parameters between 1 and 2 OpenBLAS threads, on the
    same machine and seed.  :func:`railopt.optimize.runner.run_study` runs
    inside this context, so a study gives the command line's answer from any
    session; outside it the session's own setting is untouched.

    The scan of the loaded libraries (about 2 ms) is made once and again only
    after a module was imported since (a BLAS arrives with the module that
    links it).
    """
    import sys
    from threadpoolctl import ThreadpoolController
    if _BLAS_SCAN[0] is None or _BLAS_SCAN[1] != len(sys.modules):
        _BLAS_SCAN[:] = [ThreadpoolController(), len(sys.modules)]
    return _BLAS_SCAN[0].limit(limits=1, user_api="blas")


#: the threadpoolctl controller :func:`one_blas_thread` limits and the number of modules loaded when it was made
_BLAS_SCAN: list = [None, -1]


def env_off(name: str) -> bool:
    """The environment variable ``name`` switches something off: ``0``, ``false``, ``no`` or ``off``."""
    return _os.environ.get(name, "1") in ("0", "false", "no", "off")


class SizedValues(dict):
    """Values that carry their :func:`population_size` (``size``), as :func:`railopt.system.as_arrays`
    returns them: the size is taken several times per closed-loop build, and such a mapping is not
    changed after it is made."""

    __slots__ = ("size",)


def population_size(values) -> int:
    """Designs in a mapping of values: the largest ``np.size`` of its values (an array's ``size`` read
    directly; a :class:`SizedValues` gives its own)."""
    if type(values) is SizedValues:
        return values.size
    import numpy as np
    return max((v.size if isinstance(v, np.ndarray) else np.size(v)) for v in values.values())


#: most worker threads ``RAILOPT_THREADS`` may ask for
MAX_THREADS = 1024


def threads_from_env(default: int) -> int:
    """Worker threads from the environment variable ``RAILOPT_THREADS`` (unset or empty: ``default``).

    Raises ValueError with one line when it is not a whole number 1..MAX_THREADS.
    """
    text = _os.environ.get("RAILOPT_THREADS", "").strip()
    if not text or text == "0":
        return default
    if not (text.isascii() and text.isdigit()) or not 1 <= int(text) <= MAX_THREADS:
        shown = text if len(text) <= 20 and text.isprintable() else text[:17] + "..."
        raise ValueError(f"RAILOPT_THREADS: expected a whole number of worker threads 1..{MAX_THREADS} "
                         f"(or unset), got {shown!r}")
    return int(text)

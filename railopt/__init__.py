"""railopt: multiobjective design of railway secondary suspensions with inerters and active control."""
import os as _os

# The evaluator works on many small matrices (n ~ 30): multithreaded BLAS only adds
# synchronisation cost there (measured: a 22x22 expm 0.05 ms on one thread, 12.7 ms on
# two under load).  Parallelism comes from the batch instead.  Set before numpy loads;
# a user who imported numpy first keeps their own setting.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"

"""One entry point from a study and a population to its index table.

``evaluate_study(study, X)`` is what the optimiser calls: ``X`` is the
population (P x k, physical units, columns in ``study.free`` order) and the
result a pandas table with one row per design (index columns of
:mod:`railopt.analysis.indices`, or of the lateral model for lateral studies)
and a boolean ``stable`` column; unstable rows hold NaN in the indices and are
treated as infeasible by the optimiser, never written as NaN to a CSV.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .study import Study

__all__ = ["evaluate_study"]


def evaluate_study(study: Study, X: np.ndarray | None = None, method: str = "covariance") -> pd.DataFrame:
    """Index table for the population ``X`` of ``study`` (``X`` None: the study's own design)."""
    if study.kind == "lateral":
        from .lateral.evaluate import evaluate_lateral
        return evaluate_lateral(study, X)
    from .analysis.indices import evaluate
    return evaluate(study.design_values(X), study.config, method)

"""Quarter-vehicle analysis of the inerter's potential (thesis Ch. 4).

:mod:`.model` builds the quarter vehicle of Fig. 4.1 from the side-view
model's airspring networks; :mod:`.analysis` gives J1, dJ1 (Eq. 4.1), the
dissipated powers (Eq. 4.2-4.3), maps (Fig. 4.2, 4.7-4.10) and the bounded
optimum; :mod:`.energy` the kinetic-energy study of Section 4.3 (Fig. 4.4-4.6);
:mod:`.plots` draws them.
"""
from .analysis import QuarterSetup, evaluate_quarter, grid_map, nominal_j1, optimise
from .model import QV_PARAMS, QuarterError, build_quarter, quarter_block, resolve, secondary_tree

__all__ = ["QuarterSetup", "evaluate_quarter", "grid_map", "nominal_j1", "optimise", "QV_PARAMS", "QuarterError",
           "build_quarter", "quarter_block", "resolve", "secondary_tree"]

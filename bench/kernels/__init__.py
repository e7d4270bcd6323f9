"""Pure, batched numerical kernels: arrays in, arrays out.

Nothing here reads configs or files, draws random numbers, logs or plots. Every function
accepts a leading batch axis (realisations) and returns arrays with the same leading axis.
"""

from .era import era
from .hankel import hankel, split_shifted
from .modal import assign_to_modes, continuous_poles, frequency_damping, sorted_by_frequency
from .mstd import mstd, shift_matrix
from .subspace import PoleEstimate, leading_svd

#: Estimators by config name; each is ``f(y, columns, order) -> PoleEstimate``.
ESTIMATORS = {"era": era, "mstd": mstd}

__all__ = [
    "ESTIMATORS",
    "PoleEstimate",
    "assign_to_modes",
    "continuous_poles",
    "era",
    "frequency_damping",
    "hankel",
    "leading_svd",
    "mstd",
    "shift_matrix",
    "sorted_by_frequency",
    "split_shifted",
]

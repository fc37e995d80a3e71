"""The utility model of the paper's section III-B: features, optimal trajectories, inverse optimal control.

* :mod:`.features`: the case study's speed / acceleration / jerk / proximity features and the linear
  utility u = theta^T sum_k phi_k (eq. ``linear_cost``), numpy and casadi from one code;
* :mod:`.trajectories`: the three best-achievable utilities of Assumption 2 (``pair_utilities``);
* :mod:`.solver`: the interior-point solver behind them (problem class, starts, utilities), and
  :mod:`.interior_point` its compiled kernel (numba);
* :mod:`.ioc`: theta by continuous inverse optimal control (Levine & Koltun 2012).
"""

from cpt_predictor.utility.features import HISTORY, feature_sums, feature_values, linear_utility, utility
from cpt_predictor.utility.trajectories import PairUtilities, pair_utilities

__all__ = [
    "HISTORY",
    "PairUtilities",
    "feature_sums",
    "feature_values",
    "linear_utility",
    "pair_utilities",
    "utility",
]

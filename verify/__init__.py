"""Independent exact-search oracle for the biframe-graph gait problem.

This package never imports :mod:`gaitjax`; it depends only on numpy and the
standard library, so it can check gaitjax's solvers from the outside.  The
folder ``verify/`` installs as the package ``gaitjax_verify`` (a top-level
name ``verify`` could collide with another distribution's).

A path ``x = (x_0, ..., x_{N-1})`` picks one of ``M`` candidates per frame. Its
cost is the left-to-right sum ``C[0, x_0, x_1, x_2] + C[1, x_1, x_2, x_3] + ...``
over a dense ``(N-2, M, M, M)`` float64 array ``C``; ``+inf`` forbids a triple.
Results are ordered by ``(cost, path)``, ``path`` compared lexicographically.
"""

from ._brute import brute_force
from ._dense import dense_triple_costs, numpy_triple_costs, triple_cost_reference
from ._dp import dp_optimum, k_best

__all__ = [
    "brute_force",
    "dense_triple_costs",
    "dp_optimum",
    "k_best",
    "numpy_triple_costs",
    "triple_cost_reference",
]

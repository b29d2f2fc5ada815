"""fode.studies: convergence (EOC) and work-precision studies, benchmark problems, peers.

* :mod:`fode.studies.convergence` -- :func:`~fode.studies.convergence.convergence`,
  :class:`~fode.studies.convergence.ConvergenceTable`,
  :func:`~fode.studies.convergence.empirical_order`;
* :mod:`fode.studies.convergence_plot` -- log-log plots of convergence tables;
* :mod:`fode.studies.work_precision` -- :func:`measure_work_precision`, error against
  wall time, and the adaptive-against-uniform study;
* :mod:`fode.studies.speed` -- wall time of fode's PECE against N and against pycaputo;
* the problems with exact references are the one catalogue, :mod:`fode.verification.exact`;
* :mod:`fode.studies.peers` -- the same problems solved by pycaputo (optional).

Examples
--------
>>> from fode.studies import empirical_order
>>> print(empirical_order([0.1, 0.05], [1e-2, 2.5e-3]))
[2.]
"""

from __future__ import annotations

from fode.studies.convergence import ConvergenceTable, convergence, empirical_order
from fode.studies.work_precision import measure_work_precision

__all__ = ["ConvergenceTable", "convergence", "empirical_order", "measure_work_precision"]

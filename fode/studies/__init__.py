"""fode.studies: convergence (EOC) and work-precision studies, benchmark problems, peers."""
from __future__ import annotations

from fode.studies.convergence import ConvergenceTable, convergence, empirical_order
from fode.studies.work_precision import work_precision

__all__ = ["ConvergenceTable", "convergence", "empirical_order", "work_precision"]

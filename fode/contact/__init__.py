"""fode.contact: normal contact laws (paper Eqs. 7-10), their calibration, analytic
references and the single-contact rebound analysis."""

from __future__ import annotations

from fode.contact.laws import (
    LAW_NAMES,
    RELEASE_CRITERIA,
    ContactLaw,
    Fractional,
    KuwabaraKono,
    LinearSpringDashpot,
    WaltonBraun,
    law_from_name,
)

# imported eagerly: a lazy attribute would be shadowed by the submodule of the same name once
# that is imported (``from fode.contact import rebound`` must give the function)
from fode.contact.rebound import ReboundResult, rebound

__all__ = [
    "LAW_NAMES",
    "RELEASE_CRITERIA",
    "ContactLaw",
    "Fractional",
    "KuwabaraKono",
    "LinearSpringDashpot",
    "WaltonBraun",
    "law_from_name",
    "rebound",
    "ReboundResult",
    "calibrate_kuwabara_kono",
    "analytic_rebound",
]


def __getattr__(name: str):
    # calibration/analytic import scipy.optimize and mpmath: load them on first use
    if name == "calibrate_kuwabara_kono":
        from fode.contact.calibration import calibrate_kuwabara_kono

        return calibrate_kuwabara_kono
    if name == "analytic_rebound":
        from fode.contact.analytic import analytic_rebound

        return analytic_rebound
    raise AttributeError(f"module 'fode.contact' has no attribute {name!r}")

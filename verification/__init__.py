"""fode.verification: mpmath references, sympy checks, exact-solution catalogue, reports."""

"""fode.verification: mpmath references, sympy checks, exact-solution catalogue (the report of `fode verify` is fode.reproduce.verification)."""

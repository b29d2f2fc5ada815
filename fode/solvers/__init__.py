"""fode.solvers."""

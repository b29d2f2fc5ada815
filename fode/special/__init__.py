"""fode.special."""

"""fode.contact."""

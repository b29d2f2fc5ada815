"""fode.studies."""

"""fode.scenes."""

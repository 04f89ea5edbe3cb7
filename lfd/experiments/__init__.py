"""lfd.experiments."""

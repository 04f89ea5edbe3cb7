"""lfd.align."""

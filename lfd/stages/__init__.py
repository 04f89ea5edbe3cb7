"""lfd.stages."""

"""lfd.sim."""

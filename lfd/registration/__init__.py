"""lfd.registration."""

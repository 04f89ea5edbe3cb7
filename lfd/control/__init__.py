"""lfd.control."""

"""mt3.eval."""

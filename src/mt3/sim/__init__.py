"""mt3.sim."""

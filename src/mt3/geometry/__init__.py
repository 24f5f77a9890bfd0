"""mt3.geometry."""

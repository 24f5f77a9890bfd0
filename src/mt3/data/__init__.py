"""mt3.data."""

"""mt3.perception."""

"""mt3.policies."""

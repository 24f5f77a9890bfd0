"""mt3.retrieval."""

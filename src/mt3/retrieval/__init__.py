"""mt3.retrieval: language-to-skill matching and hierarchical (skill, then geometry) retrieval."""

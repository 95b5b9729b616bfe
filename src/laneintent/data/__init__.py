"""Data: trajectory sources, the canonical schema, sites, lane changes, windows and the split."""

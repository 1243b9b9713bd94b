"""pytest plugin entry point (filled by the regression issue)."""

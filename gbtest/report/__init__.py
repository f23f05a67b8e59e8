"""Reports of a run under reports/<run-id>/."""

"""The fault catalogue and how faults act."""

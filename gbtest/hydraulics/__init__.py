"""Gearbox hydraulics: one circuit description, an acausal and a causal formulation."""

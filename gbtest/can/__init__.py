"""CAN: the DBC contract, E2E protection, bus profiles. Knows nothing of the physics."""

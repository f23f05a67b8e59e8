"""gbtest: hardware-in-the-loop verification suite for automatic-gearbox controllers."""

__version__ = "0.1.0"

"""Unit conversions at the edges (parameter files, reports, CLI); SI inside."""

import math

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
BAR = 1e5  # Pa per bar
KMH = 1.0 / 3.6  # m/s per km/h
G = 9.80665  # m/s², standard gravity

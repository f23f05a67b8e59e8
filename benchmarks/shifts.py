"""Shift quality over the suite's closed-loop shifts: python benchmarks/shifts.py (the same as
`gbtest bench shifts`)."""

from gbtest.bench.shifts import print_shifts, shift_table

if __name__ == "__main__":
    print_shifts(shift_table())

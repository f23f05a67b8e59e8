"""Vehicle-level figures of the reference car against the real one (issue 14):
`python benchmarks/vehicle.py` (the same as `gbtest bench vehicle`)."""

from gbtest.bench.vehicle import bench_vehicle, print_table

if __name__ == "__main__":
    print_table(bench_vehicle())

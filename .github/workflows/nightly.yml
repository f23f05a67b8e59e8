# Nightly: the scenario suite against the virtual EGS running as a separate process on a
# virtual CAN interface (vcan0), as if it were hardware; the vcan tests run here too.
name: nightly
on:
  schedule: [{ cron: "17 2 * * *" }]
  workflow_dispatch:

jobs:
  vcan:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: { python-version: "3.11" }
      - run: pip install -e ".[test]"
      - name: Bring up vcan0
        run: |
          sudo apt-get update
          sudo apt-get -y install "linux-modules-extra-$(uname -r)" socat
          sudo modprobe vcan
          sudo ip link add dev vcan0 type vcan
          sudo ip link set up vcan0
      - name: Tests, the vcan ones included
        run: pytest -m "vcan or not vcan"
      - name: The input fuzzer, many more examples with fresh random seeds
        run: GBTEST_FUZZ_EXAMPLES=300 GBTEST_FUZZ_RANDOM=1 pytest tests/integration/test_fuzz_inputs.py
      - name: The scenario suite against the virtual EGS on vcan0, as hardware
        # A fresh EGS process per scenario, as a bench power-cycles its ECU: an emergency
        # program entered by one fault scenario must not carry over into the next.
        run: |
          status=0
          for f in scenarios/*.toml scenarios/faults/*.toml; do
            # an open-loop scenario has no controller: --controller hardware is refused there
            grep -q '^controller = "virtual"' "$f" || continue
            gbtest egs --bus socketcan:vcan0 >> egs.log 2>&1 &
            egs=$!
            sleep 1
            gbtest run --controller hardware --bus socketcan:vcan0 \
              --out "reports/nightly/$(basename "$f" .toml)" "$f" || status=1
            kill "$egs"; wait "$egs" || true
          done
          exit $status
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: nightly-reports
          path: |
            reports/
            egs.log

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
      - name: Virtual EGS as a separate process on vcan0
        run: gbtest egs --bus socketcan:vcan0 > egs.log 2>&1 &
      - name: Closed-loop scenarios against it, as hardware
        run: |
          sleep 2
          gbtest run --controller hardware --bus socketcan:vcan0 --out reports/nightly \
            scenarios/paper_n12_closed_loop.toml scenarios/part_load_upshifts.toml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: nightly-reports
          path: |
            reports/
            egs.log

"""The MSL Rotational examples rebuilt as network files, against the Dymola reference results.

The event instants and final values below are read from the MAP-LIB reference CSVs (Dymola,
DASSL, tolerance 1e-6) so that these tests run anywhere; the whole-curve comparisons read the
CSVs from ../shared/validation/msl/ and skip where it is absent.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from support import REFERENCE

from gbtest.mechanics.friction import BACKWARD, FORWARD, FREE, STUCK
from gbtest.mechanics.loader import load_network
from gbtest.mechanics.simulate import Result, simulate

NETWORKS = REFERENCE / "networks" / "msl"

# element -> [(instant s, new mode)], from the reference CSV mode columns / docs/mechanics.md §3.
EVENTS = {
    "coupled_clutches": {
        "clutch1": [
            (0.79165828, STUCK),
            (0.83110851, BACKWARD),
            (0.90684914, STUCK),
            (1.00029586, BACKWARD),
            (1.25, FREE),
        ],
        "clutch2": [(0.4, BACKWARD), (0.70962146, STUCK)],
        "clutch3": [(0.9, BACKWARD), (1.14396963, STUCK)],
    },
    "one_way_clutch": {
        "oneWayClutch": [
            (0.08028, STUCK),
            (0.166668, FORWARD),
            (0.430677, STUCK),
            (0.95, FORWARD),
            (1.05, STUCK),
            (1.166668, FORWARD),
            (1.756204, STUCK),
        ],
    },
    "simple_gear_shift": {
        "clutch": [(2.0, BACKWARD), (2.11079038, STUCK)],
        "brake": [(2.04081636, FORWARD), (2.1, FREE)],
    },
}
STOP = {"coupled_clutches": 1.5, "one_way_clutch": 2.0, "simple_gear_shift": 5.0}


def run(name: str, t_eval: np.ndarray | None = None) -> Result:
    return simulate(load_network(NETWORKS / f"{name}.toml"), STOP[name], t_eval=t_eval)


@pytest.mark.parametrize("name", sorted(EVENTS))
def test_every_mode_change_within_1ms_of_the_reference(name: str) -> None:
    res = run(name)
    for element, expected in EVENTS[name].items():
        got = [(ev.t, ev.new) for ev in res.changes(element)]
        assert [m for _, m in got] == [m for _, m in expected], (element, got)
        for (t_got, _), (t_ref, _) in zip(got, expected, strict=True):
            assert abs(t_got - t_ref) < 1e-3, (element, t_got, t_ref)


def test_coupled_clutches_final_values() -> None:
    res = run("coupled_clutches")
    assert res.angle("J1")[-1] == pytest.approx(7.4860921838966794, abs=1e-3)
    assert res.speed("J1")[-1] == pytest.approx(3.2470345652406571, abs=1e-3)
    assert res.slip("clutch1")[-1] == pytest.approx(-0.78382696434297217, abs=1e-3)
    assert abs(res.slip("clutch2")[-1]) < 1e-9
    assert abs(res.slip("clutch3")[-1]) < 1e-9


def test_coupled_clutches_with_the_normal_force_as_a_list(tmp_path: Path) -> None:
    """clutch1's f_normalized as [sine, 0.0], a sum: free at 1.25 s as the reference, then
    engaged again at 3.75 s when cos(0.4 pi t) turns positive; up to 1.5 s the run is the
    MSL one."""
    text = (NETWORKS / "coupled_clutches.toml").read_text()
    plain = 'f_normalized = { type = "sine", amplitude = 1.0, f = 0.2, phase = 1.570796326794897 }'
    assert plain in text
    variant = tmp_path / "coupled_clutches_list.toml"
    variant.write_text(text.replace(plain, f"f_normalized = [{plain[15:]}, 0.0]"))
    res = simulate(load_network(variant), 4.5)
    got = [(ev.t, ev.new) for ev in res.changes("clutch1")]
    want = [*EVENTS["coupled_clutches"]["clutch1"]]
    assert [m for _, m in got[: len(want)]] == [m for _, m in want], got
    for (t_got, _), (t_ref, _) in zip(got, want, strict=False):
        assert abs(t_got - t_ref) < 1e-3, (t_got, t_ref)
    after = got[len(want) :]
    assert after and after[0][1] != FREE and abs(after[0][0] - 3.75) < 1e-6, after
    i = int(np.searchsorted(res.t, 1.5))
    assert res.speed("J1")[i] == pytest.approx(3.2470345652406571, abs=1e-3)


def test_one_way_clutch_final_values() -> None:
    res = run("one_way_clutch")
    assert res.angle("inertiaIn")[-1] == pytest.approx(-0.21233087268389922, abs=1e-3)
    assert res.speed("inertiaIn")[-1] == pytest.approx(-0.24997891423672405, abs=1e-3)
    assert res.slip("oneWayClutch")[-1] == pytest.approx(0.0, abs=1e-9)


def test_simple_gear_shift_final_values_and_ratios() -> None:
    res = run("simple_gear_shift")
    assert res.speed("engine")[-1] == pytest.approx(8.0900299437797401, abs=1e-3)
    assert res.speed("load")[-1] == pytest.approx(8.0900299437797596, abs=1e-3)
    assert res.angle("load")[-1] == pytest.approx(23.365245391826978, abs=1e-3)
    # 1st: the brake holds the ring, w_load/w_engine = 1/(1 + 1.5); after the shift 1:1.
    i = np.searchsorted(res.t, 1.5)
    assert res.speed("load")[i] / res.speed("engine")[i] == pytest.approx(0.4, abs=1e-9)


# --- whole curves ------------------------------------------------------------------------
def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    cols = {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}
    # Event instants appear twice (left and right limit): keep grid points only.
    t = cols["time"]
    keep = np.ones(len(t), bool)
    keep[1:] &= np.diff(t) > 0
    keep[:-1] &= np.diff(t) > 0
    return {k: v[keep] for k, v in cols.items()}


CURVES = {
    "coupled_clutches": (
        "CoupledClutches.csv",
        {
            "J1.w": lambda r: r.speed("J1"),
            "J1.phi": lambda r: r.angle("J1"),
            "clutch1.w_rel": lambda r: r.slip("clutch1"),
            "clutch2.w_rel": lambda r: r.slip("clutch2"),
            "clutch3.w_rel": lambda r: r.slip("clutch3"),
        },
    ),
    "one_way_clutch": (
        "OneWayClutch.csv",
        {
            "inertiaIn.w": lambda r: r.speed("inertiaIn"),
            "inertiaIn.phi": lambda r: r.angle("inertiaIn"),
            "oneWayClutch.w_rel": lambda r: r.slip("oneWayClutch"),
        },
    ),
    "simple_gear_shift": (
        "SimpleGearShift.csv",
        {
            "engine.w": lambda r: r.speed("engine"),
            "load.w": lambda r: r.speed("load"),
            "clutch.w_rel": lambda r: r.slip("clutch"),
            "load.phi": lambda r: r.angle("load"),
        },
    ),
}


@pytest.mark.parametrize("name", sorted(CURVES))
def test_curves_within_1e_3_of_range_away_from_events(name: str, msl_results: Path) -> None:
    csv_name, signals = CURVES[name]
    ref = read_csv(msl_results / csv_name)
    t = ref["time"]
    res = run(name, t_eval=t)
    events = [t_ev for evs in EVENTS[name].values() for t_ev, _ in evs]
    away = np.all(np.abs(t[:, None] - np.array(events)[None, :]) > 2e-3, axis=1)
    for col, get in signals.items():
        sim, want = get(res)[away], ref[col][away]
        span = float(np.ptp(ref[col]))
        err = float(np.max(np.abs(sim - want)))
        assert err <= 1e-3 * span, f"{col}: max error {err:.3g} > 1e-3 x range {span:.3g}"

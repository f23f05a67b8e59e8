"""The EGS calibration's shift-phase and fill-temperature tables: every phase value the
controller needs is required by name, and the fast fill's temperature factor is the EGS52's
high-fill times read as a curve (held at its ends)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from support import REFERENCE

from gbtest.egs.calibration import load_calibration
from gbtest.errors import InputError

CALIBRATION = REFERENCE / "egs" / "calibration.toml"


def test_the_fast_fill_factor_follows_the_oil_temperature() -> None:
    cal = load_calibration(CALIBRATION)
    assert cal.fill_factor(-20.0) == pytest.approx(600.0 / 160.0)  # EGS52 K1, -20 °C over 60 °C
    assert cal.fill_factor(-40.0) == pytest.approx(3.75)  # held below the table
    assert cal.fill_factor(80.0) == 1.0
    assert 1.375 < cal.fill_factor(20.0) < 2.25
    # an element with its own curve (measured on the plant) uses it, the others the common one
    assert cal.fast_factor("A", -20.0) == pytest.approx(7.7)
    assert cal.fast_factor("E", -10.0) == pytest.approx(3.2)
    assert cal.fast_factor("B", -20.0) == pytest.approx(3.75)
    assert cal.fast_factor("A", 80.0) == cal.fast_factor("E", 80.0) == 1.0


def _edited(tmp_path: Path, pattern: str, repl: str) -> Path:
    text = CALIBRATION.read_text()
    new = re.sub(pattern, repl, text, count=1, flags=re.M)
    assert new != text
    f = tmp_path / "calibration.toml"
    f.write_text(new)
    return f


def test_a_missing_phase_value_is_named(tmp_path: Path) -> None:
    f = _edited(tmp_path, r"^inertia_kp_nm = .*\n", "")
    with pytest.raises(InputError, match=r"phases\.inertia_kp_nm"):
        load_calibration(f)


def test_an_unknown_phase_value_is_refused(tmp_path: Path) -> None:
    f = _edited(tmp_path, r"^inertia_kp_nm = ", "inertia_kp = ")
    with pytest.raises(InputError, match=r"phases"):
        load_calibration(f)


def test_a_fill_temperature_table_must_rise(tmp_path: Path) -> None:
    f = _edited(tmp_path, r"^fast_factor = .*$", "fast_factor = [[25.0, 1.4], [5.0, 2.2]]")
    with pytest.raises(InputError, match=r"fill_temperature\.fast_factor"):
        load_calibration(f)


@pytest.mark.parametrize("key", ["eds_p_max_bar", "channel_gain", "line_gain"])
def test_what_the_controller_divides_by_must_be_above_zero(tmp_path: Path, key: str) -> None:
    f = _edited(tmp_path, rf"^{key} = [0-9.]+", f"{key} = 0.0")
    with pytest.raises(InputError, match=rf"hardware\.{key}.*> 0"):
        load_calibration(f)

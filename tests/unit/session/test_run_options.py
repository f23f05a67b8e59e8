"""The command line's choices: one message style for every refusal."""

from __future__ import annotations

from pathlib import Path

import pytest

from gbtest.errors import GbtestError
from gbtest.session.options import bus_choice, check_tolerances, one_of


def test_one_of_names_the_option_and_the_choices() -> None:
    one_of("--model", None, ("causal", "acausal"))  # not given: nothing to check
    one_of("--model", "acausal", ("causal", "acausal"))
    with pytest.raises(GbtestError, match=r"^--model: expected causal or acausal$"):
        one_of("--model", "quantum", ("causal", "acausal"))
    with pytest.raises(GbtestError, match=r"^--what: expected scenarios, faults or all$"):
        one_of("--what", "x", ("scenarios", "faults", "all"))


@pytest.mark.parametrize(
    "p_tol,time_tol,zero_time,message",
    [
        (-1.0, 0.01, True, "--p-tol: expected a pressure >= 0 bar, got -1"),
        (float("nan"), 0.01, True, "--p-tol: expected a pressure >= 0 bar, got nan"),
        (0.3, -0.5, True, "--time-tol: expected a time >= 0 s, got -0.5"),
        (0.3, 0.0, False, "--time-tol: expected a time > 0 s, got 0"),
        (0.3, float("nan"), False, "--time-tol: expected a time > 0 s, got nan"),
    ],
)
def test_bad_tolerances_are_refused_naming_option_bound_and_value(
    p_tol: float, time_tol: float, zero_time: bool, message: str
) -> None:
    with pytest.raises(GbtestError) as caught:
        check_tolerances(p_tol, time_tol, zero_time=zero_time)
    assert str(caught.value) == message and caught.value.exit_code == 2


def test_zero_tolerances_are_a_tube_where_the_command_allows_them() -> None:
    check_tolerances(0.0, 0.0)  # run --against and diff: an exact comparison
    check_tolerances(0.0, 1e-3, zero_time=False)  # compare: a grid step > 0


def test_the_bus_option_wins_over_the_config_file(tmp_path: Path) -> None:
    config = tmp_path / "gbtest.toml"
    config.write_text('[bus]\ninterface = "socketcan"\nchannel = "vcan7"\n')
    assert bus_choice(None, None, None) is None
    from_config = bus_choice(None, None, config)
    assert from_config is not None and from_config.channel == "vcan7"
    given = bus_choice("virtual:bench", 500_000, config)
    assert given is not None and (given.interface, given.channel) == ("virtual", "bench")
    assert given.bitrate == 500_000

"""Loading a run's files (a bad one aside, the others load) and selecting with -k and
--variant."""

from __future__ import annotations

from pathlib import Path

import pytest
from support import ROOT

from gbtest.errors import GbtestError
from gbtest.session.expression import parse
from gbtest.session.selection import load_files, marked, matches, select, survey

SWEEP = ROOT / "sweeps" / "fill_pressure_E.toml"


def test_a_bad_file_is_kept_aside_and_the_others_load(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 1\n")
    files = [ROOT / "scenarios" / "stall_test.toml", bad, SWEEP]
    loaded = load_files(files)
    assert [f for f, _ in loaded.bad] == [bad] and "bad.toml" in str(loaded.bad[0][1])
    assert loaded.variants[0].scenario.name == "stall_test"
    assert set(loaded.sweeps) == {"fill_pressure_E"}
    assert loaded.size("fill_pressure_E") == len(loaded.variants) - 1 > 1
    assert loaded.size(None) == 0  # a plain scenario is no sweep
    assert [s.error is None for s in survey(files)] == [True, False, True]


def test_k_matches_name_tags_or_the_start_of_the_id() -> None:
    sc = load_files([ROOT / "scenarios" / "paper_n12.toml"]).variants[0].scenario
    assert matches(sc, "abcdef", None) and matches(sc, "abcdef", "")
    assert matches(sc, "abcdef", "n12") and matches(sc, "abcdef", "abc")
    assert not matches(sc, "abcdef", "cde")  # inside an id: would pick unrelated variants
    assert "garage" in sc.tags and "garage" not in sc.name and matches(sc, "abcdef", "arag")
    assert not matches(sc, "abcdef", "no_such_text")


def test_k_and_m_take_expressions_as_pytest_does() -> None:
    sc = load_files([ROOT / "scenarios" / "paper_n12.toml"]).variants[0].scenario
    assert sc.tags == ["paper", "garage", "upshift", "open-loop"]
    assert matches(sc, "abcdef", "paper and not closed")
    assert not matches(sc, "abcdef", "paper and closed")
    assert matches(sc, "abcdef", "closed or n12") and matches(sc, "abcdef", "not (closed or x)")
    assert matches(sc, "abcdef", "(garage or fault) and abc")  # a tag's text, the id's start
    assert marked(sc, parse("upshift and not fault", "-m"))
    assert not marked(sc, parse("up", "-m"))  # -m: whole tags
    assert marked(sc, None)


@pytest.mark.parametrize(
    "text,message",
    [
        ("paper and", "-k 'paper and': expected a name at the end"),
        ("paper n12", "-k 'paper n12': expected and, or or the end before 'n12'"),
        ("(paper or n12", "-k '(paper or n12': expected ')' at the end"),
        ("and paper", "-k 'and paper': expected a name at 'and'"),
        ("  ", "-k '  ': expected a name, or names joined by and/or/not"),
    ],
)
def test_a_malformed_expression_is_one_line_naming_where(text: str, message: str) -> None:
    with pytest.raises(GbtestError) as got:
        parse(text, "-k")
    assert str(got.value) == message


def test_variant_ids_narrow_what_k_selects() -> None:
    loaded = load_files([ROOT / "scenarios" / "stall_test.toml", SWEEP])
    ids = [f"{k:02d}{'a' * 14}" for k in range(len(loaded.variants))]
    assert [p.run_id for p in select(loaded.variants, ids, None, [])] == ids
    assert [p.run_id for p in select(loaded.variants, ids, None, ["01", "03a"])] == [ids[1], ids[3]]
    picked = select(loaded.variants, ids, "fast_s=0.12,", [])
    assert picked and all("fast_s=0.12," in p.scenario.name for p in picked)
    assert select(loaded.variants, ids, "stall", ["01"]) == []

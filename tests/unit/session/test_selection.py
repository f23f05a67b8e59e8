"""Loading a run's files (a bad one aside, the others load) and selecting with -k and
--variant."""

from __future__ import annotations

from pathlib import Path

from support import ROOT

from gbtest.session.selection import load_files, matches, select, survey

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
    assert not matches(sc, "abcdef", "no such text")


def test_variant_ids_narrow_what_k_selects() -> None:
    loaded = load_files([ROOT / "scenarios" / "stall_test.toml", SWEEP])
    ids = [f"{k:02d}{'a' * 14}" for k in range(len(loaded.variants))]
    assert [p.run_id for p in select(loaded.variants, ids, None, [])] == ids
    assert [p.run_id for p in select(loaded.variants, ids, None, ["01", "03a"])] == [ids[1], ids[3]]
    picked = select(loaded.variants, ids, "fast_s=0.12,", [])
    assert picked and all("fast_s=0.12," in p.scenario.name for p in picked)
    assert select(loaded.variants, ids, "stall", ["01"]) == []

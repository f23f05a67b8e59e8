"""junit.xml: one test case per scenario, for CI dashboards. A failed scenario is a
<failure> with its reasons, an error (bad file, broken run, silent controller) an <error>, an
expected failure a <skipped> naming why it is expected. The requirements its checks trace to
(``id = "REQ-..."`` on an expectation) are the test case's properties: ``requirements``, the
ids comma-separated (as Xray and similar importers read them), and ``requirement REQ-...``
= pass or fail for each."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from gbtest.paths import write_atomic
from gbtest.schema import Entry
from gbtest.scoring.results import requirement_verdicts


def _classname(file: str) -> str:
    """scenarios/faults/can_timeout.toml -> scenarios.faults (the folder, dotted)."""
    parent = Path(file).parent
    return ".".join(parent.parts) or "scenarios"


def junit_xml(entries: list[Entry]) -> str:
    counts = {"tests": len(entries), "failures": 0, "errors": 0, "skipped": 0}
    total = 0.0
    suite = ET.Element("testsuite", name="gbtest")
    for e in entries:
        wall = float(e.get("wall_s", 0.0))
        total += wall
        case = ET.SubElement(
            suite,
            "testcase",
            classname=_classname(e.get("file", "")),
            name=e["name"],
            time=f"{wall:.3f}",
            file=e.get("file", ""),
        )
        verdicts = requirement_verdicts(e.get("checks", []))
        if verdicts:
            props = ET.SubElement(case, "properties")
            ET.SubElement(props, "property", name="requirements", value=", ".join(verdicts))
            for req, ok in verdicts.items():
                ET.SubElement(props, "property", name=f"requirement {req}",
                              value="pass" if ok else "fail")  # fmt: skip
        reasons = "\n".join(e.get("failures", []))
        first = reasons.splitlines()[0] if reasons else ""
        if e["verdict"] == "fail":
            counts["failures"] += 1
            ET.SubElement(case, "failure", message=first, type="expectation").text = reasons
        elif e["verdict"] == "error":
            counts["errors"] += 1
            ET.SubElement(case, "error", message=first, type="error").text = reasons
        elif e["verdict"] == "xfail":
            counts["skipped"] += 1
            ET.SubElement(case, "skipped", message=f"expected failure: {first}").text = reasons
    for key, n in counts.items():
        suite.set(key, str(n))
    suite.set("time", f"{total:.3f}")
    root = ET.Element("testsuites", {k: str(v) for k, v in counts.items()})
    root.append(suite)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode")


def write_junit(out: Path, entries: list[Entry]) -> None:
    write_atomic(out / "junit.xml", junit_xml(entries))

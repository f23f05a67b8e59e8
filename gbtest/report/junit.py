"""junit.xml: one test case per scenario, for CI dashboards. A failed scenario is a
<failure> with its reasons, an error (bad file, broken run, silent controller) an <error>, an
expected failure a <skipped> naming why it is expected. The requirements its checks trace to
(``id = "REQ-..."`` on an expectation) are the test case's properties: ``requirements``, the
ids comma-separated (as Xray and similar importers read them), and ``requirement REQ-...``
= pass or fail for each."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from gbtest.paths import temporary_beside
from gbtest.schema import Entry
from gbtest.scoring.results import requirement_verdicts


def _classname(file: str) -> str:
    """scenarios/faults/can_timeout.toml -> scenarios.faults (the folder, dotted)."""
    parent = Path(file).parent
    return ".".join(parent.parts) or "scenarios"


def _case(e: Entry) -> ET.Element:
    wall = float(e.get("wall_s", 0.0))
    case = ET.Element(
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
        ET.SubElement(case, "failure", message=first, type="expectation").text = reasons
    elif e["verdict"] == "error":
        ET.SubElement(case, "error", message=first, type="error").text = reasons
    elif e["verdict"] == "xfail":
        ET.SubElement(case, "skipped", message=f"expected failure: {first}").text = reasons
    return case


KIND = {"fail": "failures", "error": "errors", "xfail": "skipped"}


class JunitWriter:
    """junit.xml one test case at a time: the cases go to a file beside it as they come,
    and ``close`` puts the counts (which head the file) before them, so that no more than one
    case is held however many there are."""

    def __init__(self, out: Path) -> None:
        self.path = out / "junit.xml"
        self._body = temporary_beside(self.path.with_name(self.path.name + ".cases"))
        self._f = self._body.open("w", encoding="utf-8")
        self.counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
        self.total_s = 0.0

    def add(self, e: Entry) -> None:
        case = _case(e)
        ET.indent(case, space="  ", level=2)
        self._f.write("    " + ET.tostring(case, encoding="unicode").rstrip() + "\n")
        self.counts["tests"] += 1
        if e["verdict"] in KIND:
            self.counts[KIND[e["verdict"]]] += 1
        self.total_s += float(e.get("wall_s", 0.0))

    def close(self) -> None:
        """Write junit.xml whole (or not at all: a reader never sees half of it)."""
        self._f.close()
        attrs = " ".join(f'{k}="{n}"' for k, n in self.counts.items())
        tmp = temporary_beside(self.path)
        with tmp.open("w", encoding="utf-8") as f, self._body.open(encoding="utf-8") as body:
            f.write(f'<?xml version="1.0" encoding="utf-8"?>\n<testsuites {attrs}>\n')
            f.write(f'  <testsuite name="gbtest" {attrs} time="{self.total_s:.3f}"')
            f.write(">\n" if self.counts["tests"] else " />\n")
            shutil.copyfileobj(body, f)
            f.write("  </testsuite>\n</testsuites>" if self.counts["tests"] else "</testsuites>")
        tmp.replace(self.path)
        self.discard()

    def discard(self) -> None:
        self._f.close()
        self._body.unlink(missing_ok=True)


def junit_xml(entries: Iterable[Entry]) -> str:
    counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    total = 0.0
    suite = ET.Element("testsuite", name="gbtest")
    for e in entries:
        total += float(e.get("wall_s", 0.0))
        suite.append(_case(e))
        counts["tests"] += 1
        if e["verdict"] in KIND:
            counts[KIND[e["verdict"]]] += 1
    for key, n in counts.items():
        suite.set(key, str(n))
    suite.set("time", f"{total:.3f}")
    root = ET.Element("testsuites", {k: str(v) for k, v in counts.items()})
    root.append(suite)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode")


def write_junit(out: Path, entries: Iterable[Entry]) -> None:
    writer = JunitWriter(out)
    try:
        for e in entries:
            writer.add(e)
        writer.close()
    finally:
        writer.discard()

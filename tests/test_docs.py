"""The figures of the README and the docs' measurement tables are those of the results files they name.

Every Markdown table with numbers in README.md, docs/benchmarks.md, docs/evaluation.md and
docs/synthetic-to-real.md takes them from the last ``benchmarks/results/NAME.json`` (or
``.md``, a summary a script wrote) named in the text above it (since the previous table). Each number of a data cell (not the header, not the row's label) must be a
number of that file at the cell's own rounding (17.15 matches 17.1532...; 19% matches
0.19...). So a figure cannot drift from the file a command wrote.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md", "docs/benchmarks.md", "docs/evaluation.md", "docs/synthetic-to-real.md"]
SOURCE = re.compile(r"benchmarks/results/([\w./+-]+?\.(?:json|md))")
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:,\d{3})*(?:\.\d+)?%?")


def tables(text: str):
    """(results file named above the table or None, its rows as lists of cells) per table."""
    source, rows, out = None, [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
            continue
        if rows:
            out.append((source, rows))
            rows, source = [], None
        found = SOURCE.findall(line)
        if found:
            source = found[-1]
    return out


def file_numbers(path: Path) -> list[float]:
    """Every number in a results file: a JSON file's values and the numbers inside its
    strings; every number in a Markdown file's text."""
    if path.suffix == ".md":
        return [float(m.replace(",", "")) for m in re.findall(r"-?\d+(?:,\d{3})*(?:\.\d+)?", path.read_text())]
    values = []

    def walk(x):
        if isinstance(x, bool):
            return
        if isinstance(x, (int, float)):
            values.append(float(x))
        elif isinstance(x, str):
            values.extend(float(m.replace(",", "")) for m in re.findall(r"-?\d+(?:,\d{3})*(?:\.\d+)?", x))
        elif isinstance(x, dict):
            for k, v in x.items():
                walk(k)
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    walk(json.loads(path.read_text()))
    return values


def matches(token: str, values: list[float]) -> bool:
    percent = token.endswith("%")
    text = token.rstrip("%").replace(",", "")
    decimals = len(text.split(".")[1]) if "." in text else 0
    x = float(text)
    for v in values:
        for candidate in ((v, v * 100) if percent else (v,)):
            if round(candidate, decimals) == x or abs(candidate - x) < 10 ** -decimals / 2 + 1e-12:
                return True
    return False


def data_cells(rows):
    """The cells below the header and separator, without each row's label (its first cell)."""
    return [c for _, cells in data_rows(rows, None) for c in cells]


def data_rows(rows, source):
    """(results file, the row's data cells) per row below the header: a row that names a
    results file in one of its cells takes its figures from that file, the others from
    ``source`` (the file named above the table); the row's label and that cell are not figures."""
    out = []
    for r in rows[1:]:
        if all(set(c) <= set("-: ") for c in r):
            continue  # the separator
        own = [SOURCE.findall(c) for c in r]
        named = next((f[-1] for f in own if f), None)
        out.append((named or source, [c for c, f in zip(r[1:], own[1:]) if not f]))
    return out


@pytest.mark.parametrize("doc", DOCS)
def test_every_figure_in_a_table_is_in_the_results_file_it_names(doc):
    text = (ROOT / doc).read_text()
    checked = 0
    for source, rows in tables(text):
        for row_source, cells in data_rows(rows, source):
            tokens = [t for cell in cells for t in NUMBER.findall(cell.replace("`", " "))]
            if not tokens:
                continue  # a row of words (the docs' contents, commands)
            assert row_source, f"{doc}: a table of figures names no benchmarks/results/ file above it: {rows[0]}"
            path = ROOT / "benchmarks" / "results" / row_source
            assert path.is_file(), f"{doc}: names {path}, which does not exist"
            missing = [t for t in tokens if not matches(t, file_numbers(path))]
            assert not missing, f"{doc}: table {rows[0]} has figures not in {row_source}: {missing}"
            checked += 1
    assert checked, f"{doc}: no table of figures found"


def test_the_check_catches_a_drifted_figure(tmp_path):
    """The parser and matcher above see a figure that is not in its file."""
    (tmp_path / "r.json").write_text(json.dumps({"a": 17.1532, "b": 0.1921}))
    values = file_numbers(tmp_path / "r.json")
    assert matches("17.15", values) and matches("19%", values) and matches("17", values)
    assert not matches("17.16", values) and not matches("18", values)
    text = "From benchmarks/results/r.json:\n\n| x | y |\n|---|---|\n| M | 17.16 |\n"
    (source, rows), = tables(text)
    assert source == "r.json" and data_cells(rows) == ["17.16"]

"""Each benchmark's --help describes it in whole sentences: its docstring's first paragraph,
not a first line cut where the sentence wraps."""

import ast
from pathlib import Path

import pytest

from benchmarks import described

BENCHMARKS = sorted(p for p in (Path(__file__).parents[2] / "benchmarks").glob("*.py")
                    if "ArgumentParser(" in p.read_text(encoding="utf-8"))


def test_the_description_is_the_first_paragraph_on_one_line():
    doc = "First line that\nwraps here.\n\nMore detail.\n"
    assert described(doc) == "First line that wraps here."
    assert described(None) == ""


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_benchmark_describes_itself_in_whole_sentences(path):
    source = path.read_text(encoding="utf-8")
    assert "description=described(__doc__)" in source
    text = described(ast.get_docstring(ast.parse(source), clean=False))
    assert text.endswith("."), text

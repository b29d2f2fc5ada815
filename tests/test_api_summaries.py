"""The API reference's one-line summaries are whole sentences.

Sphinx autosummary takes a docstring's first sentence as the entry's summary, and it ends
that sentence at the first ". " that is not "e.g.", "i.e." or "et al." (its
``extract_summary``): a first line such as "... (paper Eq. 7)." is cut to "... (paper Eq.".
This test reads the names of ``docs/api.rst`` (and the public members of the classes there,
which the generated pages list), cuts each first sentence by that rule and checks that the
cut leaves no open bracket and does not end in an abbreviation.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

API_RST = Path(__file__).resolve().parents[1] / "docs" / "api.rst"

#: what autosummary does not take for the end of a sentence (sphinx.ext.autosummary)
WELL_KNOWN_ABBREVIATIONS = ("et al.", "e.g.", "i.e.")
#: abbreviations that end a cut sentence when they are followed by a number
BAD_ENDINGS = ("eq.", "eqs.", "fig.", "figs.", "ref.", "sec.", "no.", "vs.", "approx.", "cf.")
_PERIODS = re.compile(r"\.(?:\s+)")


def first_sentence(doc: str) -> str:
    """The summary autosummary shows: the first paragraph cut at the first sentence end."""
    lines = []
    for line in inspect.cleandoc(doc).splitlines():
        if not line.strip():
            break
        lines.append(line.strip())
    text = " ".join(lines)
    parts = _PERIODS.split(text)
    if len(parts) == 1:
        return parts[0].strip()
    for i in range(len(parts)):
        summary = ". ".join(parts[: i + 1]).rstrip(".") + "."
        if not summary.endswith(WELL_KNOWN_ABBREVIATIONS):
            return summary
    return text


def whole_sentence_problem(summary: str) -> str | None:
    """Why ``summary`` is not a whole sentence, or None."""
    for a, b in ("()", "[]", "{}"):
        if summary.count(a) != summary.count(b):
            return f"unbalanced {a}{b}"
    if summary.count("``") % 2:
        return "an unclosed ``literal``"
    if summary.lower().endswith(BAD_ENDINGS):
        return "ends in an abbreviation"
    return None


def _resolve(name: str):
    """As autosummary does: ``MODULE.NAME`` first, then the longest importable module."""
    parts = name.split(".")
    try:
        return getattr(importlib.import_module(".".join(parts[:-1])), parts[-1])
    except (ImportError, AttributeError):
        pass
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(name)


def api_names() -> list[str]:
    names = []
    block = False
    for line in API_RST.read_text().splitlines():
        if line.startswith(".. autosummary::"):
            block = True
        elif block and line.strip() and not line.startswith(" "):
            block = False
        elif block and line.strip() and not line.strip().startswith(":"):
            names.append(line.strip())
    return names


def documented_objects() -> list[tuple[str, object]]:
    out = []
    for name in api_names():
        obj = _resolve(name)
        out.append((name, obj))
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, property):
                    member = member.fget
                if inspect.isfunction(member) or isinstance(member, (classmethod, staticmethod)):
                    out.append((f"{name}.{attr}", getattr(member, "__func__", member)))
    return out


def test_the_cut_rule_is_autosummarys():
    # the failure this test is for, and what passes
    assert first_sentence("Spring-dashpot (paper Eq. 7).\n\nMore.") == "Spring-dashpot (paper Eq."
    assert whole_sentence_problem("Spring-dashpot (paper Eq.") == "unbalanced ()"
    assert first_sentence("A law, e.g. a spring. More.") == "A law, e.g. a spring."
    assert whole_sentence_problem("A spring (equation 7 of the paper).") is None
    assert whole_sentence_problem("Final kinetic energy, as in Fig.") == "ends in an abbreviation"


def test_api_rst_names_resolve():
    names = api_names()
    assert "fode.solve" in names and "fode.contact.Fractional" in names
    assert len(names) > 30


@pytest.mark.parametrize("name,obj", documented_objects(), ids=lambda v: v if isinstance(v, str) else "")
def test_api_summary_is_a_whole_sentence(name, obj):
    doc = inspect.getdoc(obj)
    if not doc:
        pytest.skip(f"{name} has no docstring of its own")
    summary = first_sentence(doc)
    problem = whole_sentence_problem(summary)
    assert problem is None, f"{name}: summary {summary!r}: {problem}"

"""Turn sections of the README (Markdown) into reStructuredText pages at build time.

The README is the single source of the reproduction table and the measured figures; the
docs show the same text. Only the Markdown the README uses is handled: paragraphs, ``-``
lists (nested by two spaces), pipe tables, inline code, fenced code blocks and one-line
HTML comments (dropped).
"""

from __future__ import annotations

import re
from pathlib import Path


def readme_section(readme: Path, heading: str) -> list[str]:
    """The lines under ``## heading`` up to the next ``## `` heading (without it)."""
    lines = readme.read_text(encoding="utf-8").splitlines()
    out, inside = [], False
    for line in lines:
        if line.startswith("## "):
            if inside:
                break
            inside = line[3:].strip().lower() == heading.lower()
            continue
        if inside:
            out.append(line)
    if not out:
        raise ValueError(f"README has no section '## {heading}'")
    return out


def _inline(text: str) -> str:
    # outside code spans a "|" is text (|y(T)|), not the start of an rst substitution
    parts = re.split(r"((?<!`)`[^`]+`(?!`))", text)
    text = "".join(p if p.startswith("`") else p.replace("|", "\\|") for p in parts)
    text = re.sub(r"(?<!`)`([^`]+)`(?!`)", r"``\1``", text)
    return re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r"`\1 <\2>`_", text)


def _table(rows: list[str]) -> list[str]:
    cells = [
        [_inline(c.strip()) for c in r.strip().strip("|").split("|")] for r in rows
    ]
    header, body = cells[0], [r for r in cells[2:]]
    out = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header] + body:
        out.append(f"   * - {row[0]}")
        out.extend(f"     - {c}" for c in row[1:])
    return out + [""]


def markdown_to_rst(lines: list[str]) -> str:
    out: list[str] = []
    i, prev_indent = 0, None
    while i < len(lines):
        line = lines[i]
        # a one-line HTML comment (the reproduction table's markers): not shown
        if line.strip().startswith("<!--") and line.strip().endswith("-->"):
            i += 1
            continue
        if line.startswith("|"):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out += [""] + _table(lines[i:j])
            i, prev_indent = j, None
            continue
        if line.strip().startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            out += (
                ["", ".. code-block:: text", ""]
                + ["   " + s for s in lines[i + 1 : j]]
                + [""]
            )
            i, prev_indent = j + 1, None
            continue
        if line.startswith("    ") and not line.lstrip().startswith("- "):
            # an indented code block
            j = i
            while j < len(lines) and (
                lines[j].startswith("    ") or not lines[j].strip()
            ):
                j += 1
            out += ["", "::", ""] + ["   " + s[4:] for s in lines[i:j]] + [""]
            i, prev_indent = j, None
            continue
        m = re.match(r"^(\s*)- (.*)$", line)
        if m:
            indent = len(m.group(1))
            if prev_indent is not None and indent != prev_indent:
                out.append("")
            out.append(" " * indent + "- " + _inline(m.group(2)))
            prev_indent = indent
        else:
            if prev_indent is not None and line.strip() and line.startswith(" "):
                out.append(_inline(line))  # continuation of a list item
                i += 1
                continue
            if prev_indent is not None:
                out.append("")
            out.append(_inline(line))
            prev_indent = None
        i += 1
    return "\n".join(out) + "\n"


def write_pages(readme: Path, target: Path, pages: dict[str, tuple[str, str]]) -> None:
    """Write ``target/<name>.rst`` for each ``name: (title, README heading)``."""
    target.mkdir(parents=True, exist_ok=True)
    for name, (title, heading) in pages.items():
        body = markdown_to_rst(readme_section(readme, heading))
        text = f"{title}\n{'=' * len(title)}\n\n{body}"
        path = target / f"{name}.rst"
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")

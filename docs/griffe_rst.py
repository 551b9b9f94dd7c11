"""A Griffe extension: the package's reStructuredText habits, read as Markdown.

The docstrings are Google-style with Sphinx roles (``:class:`~uasfault_env.faults.Fault```),
RST simple tables (``====  ====`` borders), definition lists and ``::`` literal blocks.
mkdocstrings renders docstrings as Markdown, so before rendering this extension rewrites,
in every docstring it loads (the source files are not touched):

- a Sphinx role into an optional cross-reference (a link when the target is documented,
  inline code otherwise; a name without its module is taken from the docstring's module);
- a simple table into a Markdown table (continuation lines joined into their row);
- a definition-list term (a line followed by an indented block) into a bold line with the
  block dedented (indented, Markdown would show it as code);
- a paragraph ending in ``::`` into one ending in ``:`` (the indented block after it stays
  a code block);
- an ``Example:`` section into ``Examples:`` (Griffe's name for doctest examples; under
  the other name the doctest is read as Markdown);
- an argument entry that names several parameters (``lo, hi: travel limits``) into one
  entry per parameter, each with the description (Griffe takes one name per entry).

Loaded from ``docs/mkdocs.yml`` (``extensions: [griffe_rst.py]``).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|mod|func|meth|attr|data|exc|obj|const):`(~?)([^`<>]+)`")
BORDER = re.compile(r"^(\s*)(=+)(\s+=+)+\s*$")
PACKAGES = ("uasfault_env", "detectors", "agents", "scripts")


def _role(match: re.Match[str], module: str) -> str:
    """One Sphinx role as an autorefs reference (optional: unresolved, it is code)."""
    short, target = match.group(1) == "~", re.sub(r"\s+", "", match.group(2))
    title = target.rsplit(".", 1)[-1] if short else target
    ident = target if target.split(".", 1)[0] in PACKAGES else f"{module}.{target}"
    return f'<autoref identifier="{ident}" optional><code>{title}</code></autoref>'


def _columns(border: str) -> list[tuple[int, int]]:
    """Character spans of the ``=`` runs of a table border."""
    return [(m.start(), m.end()) for m in re.finditer(r"=+", border)]


def _cells(line: str, spans: list[tuple[int, int]]) -> list[str]:
    """A table line cut at the columns (the last column runs to the end of the line)."""
    cells = []
    for k, (lo, _) in enumerate(spans):
        hi = spans[k + 1][0] if k + 1 < len(spans) else len(line)
        cells.append(line[lo:hi].strip())
    return cells


def _table(lines: list[str], spans: list[tuple[int, int]], indent: str) -> list[str]:
    """A simple table's lines (borders included) as Markdown table lines."""
    borders = [k for k, line in enumerate(lines) if BORDER.match(line)]
    header: list[str] | None = None
    if len(borders) >= 3:  # border, header, border, body, border
        header = [" ".join(c) for c in zip(*(_cells(line, spans)
                                              for line in lines[borders[0] + 1:borders[1]]),
                                           strict=True)]
        body = lines[borders[1] + 1:borders[-1]]
    else:
        body = lines[borders[0] + 1:borders[-1]]
    rows: list[list[str]] = []
    for line in body:
        if not line.strip():
            continue
        cells = _cells(line, spans)
        if rows and not cells[0]:  # a continuation line
            rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], cells, strict=True)]
        else:
            rows.append(cells)
    if header is None:
        header = [""] * len(spans)
    out = [indent + "| " + " | ".join(header) + " |",
           indent + "|" + " --- |" * len(spans)]
    out += [indent + "| " + " | ".join(c.replace("|", "\\|") for c in row) + " |"
            for row in rows]
    return out


def _tables(text: str) -> str:
    """Every RST simple table of ``text`` as a Markdown table."""
    lines = text.split("\n")
    out: list[str] = []
    k = 0
    while k < len(lines):
        m = BORDER.match(lines[k])
        if not m:
            out.append(lines[k])
            k += 1
            continue
        spans = _columns(lines[k])
        end, count = k + 1, 1
        while end < len(lines):  # up to the third border (or the second, headerless)
            if BORDER.match(lines[end]):
                count += 1
                nxt = end + 1
                if count == 3 or nxt >= len(lines) or not lines[nxt].strip():
                    break
            end += 1
        block = lines[k:end + 1]
        if out and out[-1].strip():
            out.append("")
        out += _table(block, spans, m.group(1))
        out.append("")
        k = end + 1
    return "\n".join(out)


def _definitions(text: str) -> str:
    """RST definition lists (an unindented term, its block indented) as bold terms.

    Google sections (``Args:``) end in a colon and are left to Griffe's parser."""
    lines = text.split("\n")
    out: list[str] = []
    k = 0
    while k < len(lines):
        line = lines[k]
        nxt = lines[k + 1] if k + 1 < len(lines) else ""
        term = (line.strip() and not line.startswith(" ") and not line.rstrip().endswith(":")
                and nxt.startswith("    ") and (k == 0 or not lines[k - 1].strip())
                and not line.lstrip().startswith((">>>", "|", "-", "*")))
        if not term:
            out.append(line)
            k += 1
            continue
        out += [f"**{line.strip()}**", ""]
        k += 1
        block = []
        while k < len(lines) and (lines[k].startswith("    ") or not lines[k].strip()):
            if not lines[k].strip() and k + 1 < len(lines) and lines[k + 1].strip() \
                    and not lines[k + 1].startswith("    "):
                break
            block.append(lines[k])
            k += 1
        out += [b[4:] if b.startswith("    ") else b for b in block]
    return "\n".join(out)


SECTION = re.compile(r"^(Args|Arguments|Parameters|Attributes|Other Parameters):\s*$")
SHARED = re.compile(r"^(\s+)(\w+(?:,\s*\w+)+):(.*)$")


def _shared_arguments(text: str) -> str:
    """Entries of argument sections that name several parameters, one per parameter."""
    lines = text.split("\n")
    out: list[str] = []
    in_args = False
    k = 0
    while k < len(lines):
        line = lines[k]
        if SECTION.match(line):
            in_args = True
        elif line.strip() and not line.startswith(" "):
            in_args = False
        m = SHARED.match(line) if in_args else None
        if not m:
            out.append(line)
            k += 1
            continue
        indent = m.group(1)
        body = [m.group(3)]
        k += 1
        while k < len(lines) and lines[k].startswith(indent + " "):
            body.append("\n" + lines[k])
            k += 1
        for name in re.split(r",\s*", m.group(2)):
            out.append(f"{indent}{name}:{''.join(body)}")
    return "\n".join(out)


def markdown(text: str, module: str) -> str:
    """A docstring's RST habits rewritten as Markdown (see the module docstring)."""
    text = re.sub(r"^Example:[ \t]*$", "Examples:", text, flags=re.M)
    text = _shared_arguments(text)
    text = _tables(_definitions(text))
    text = ROLE.sub(lambda m: _role(m, module), text)
    return re.sub(r"(\S)::\n", r"\1:\n", text)


class RSTAsMarkdown(griffe.Extension):
    """Rewrite each docstring as it is loaded (see the module docstring)."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Rewrite ``obj``'s docstring, if it has one."""
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value, obj.module.path)

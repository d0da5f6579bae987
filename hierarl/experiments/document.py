"""Documents: what every summary is made of, rendered to the terminal, Markdown and HTML.

A procedure's summary (`hierarl.experiments.procedures`) and the comparison report are the same
kind of thing -- headings, paragraphs, tables of numbers, figures -- and one model serves both,
so that `hierarl run` prints in the terminal the table the Markdown file holds and the HTML
page shows. Blocks are plain data; the renderers below are the only code that knows a format.

Table cells may carry a `key` (`TableCell`): the HTML tags the cell with `data-metric`, so a
reader or a test can find a number by name rather than by position.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence, Union

from hierarl.experiments.rundir import write_atomic

__all__ = ["TableCell", "Table", "Figure", "Text", "Bullets", "Contents", "Row", "Block",
           "Document", "anchor_of"]

_NUMERIC = re.compile(r"^(—|-?[\d,]+(\.\d+)?)( \[.*\])?$")


@dataclass(frozen=True)
class TableCell:
    """A table cell; `key` tags it (`data-metric`) so a reader or a test can find the number."""

    text: str
    key: str | None = None

    @classmethod
    def interval(cls, interval: dict, fmt: str, key: str | None = None) -> "TableCell":
        """A mean with its interval (`stats.mean_interval`'s dict), "m [low, high]"."""
        return cls(f"{interval['mean']:{fmt}} [{interval['low']:{fmt}}, "
                   f"{interval['high']:{fmt}}]", key)


@dataclass
class Table:
    """A captioned table; each row has one cell per column."""

    caption: str
    columns: list[str]
    rows: list[list[Union[str, TableCell]]] = field(default_factory=list)


@dataclass(frozen=True)
class Figure:
    """An inline SVG figure; `name` is its anchor and, in Markdown, its file name."""

    name: str
    svg: str
    caption: str


@dataclass(frozen=True)
class Text:
    """A heading ("h1", "h2", "h3"), a paragraph ("p") or preformatted text ("pre"). A
    heading's `anchor` is its link target (default: made from its text)."""

    kind: str
    text: str
    anchor: str | None = None


@dataclass(frozen=True)
class Bullets:
    """A list; an item is its text, or (text, anchor) to link it to a heading's section."""

    items: list


@dataclass(frozen=True)
class Contents:
    """The table of contents: a linked list of the document's h2 headings, where it stands."""


@dataclass(frozen=True)
class Row:
    """Blocks side by side in the page (one after the other in the Markdown)."""

    blocks: list


Block = Union[Table, Figure, Text, Bullets, Contents, Row]


def anchor_of(heading: Text) -> str:
    """A heading's link target: its `anchor`, or its text lowercased with every run of other
    characters than letters and digits turned into one "-"."""
    return heading.anchor or re.sub(r"[^0-9a-z]+", "-", heading.text.lower()).strip("-")


def _text_of(cell: Union[str, TableCell]) -> str:
    return cell.text if isinstance(cell, TableCell) else cell


@dataclass
class Document:
    """A titled sequence of blocks, and its three renderings."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def html(self, css: str = "") -> str:
        """A self-contained HTML page (no script, font or style from anywhere else)."""
        return "\n".join(["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                          f"<title>{html.escape(self.title)}</title><style>{css or _CSS}"
                          f"</style></head><body>", *_html_blocks(self.blocks, self._sections()),
                          "</body></html>\n"])

    def _sections(self) -> list[Text]:
        return [b for b in _flat(self.blocks) if isinstance(b, Text) and b.kind == "h2"]

    def markdown(self, figure_dir: "str | Path | None" = None) -> str:
        """Markdown; figures are written as SVG files into `figure_dir` and linked (left out,
        with their caption said, without one)."""
        return _markdown(self.blocks, None if figure_dir is None else Path(figure_dir),
                         self._sections())

    def print(self, console: Any) -> None:
        """Print on a rich `Console`: headings as rules, tables as rich tables, figures by
        their caption (a terminal shows no SVG)."""
        _print_blocks(self.blocks, console)

    def write(self, stem: "str | Path") -> tuple[Path, Path]:
        """Write `stem.md` (figures in `stem_figures/`) and `stem.html`; their paths."""
        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        figure_dir = stem.with_name(stem.name + "_figures")
        if any(isinstance(b, Figure) for b in _flat(self.blocks)):
            figure_dir.mkdir(exist_ok=True)
        md, page = stem.with_suffix(".md"), stem.with_suffix(".html")
        write_atomic(md, self.markdown(figure_dir))
        write_atomic(page, self.html())
        return md, page


def _flat(blocks: Sequence[Block]) -> list[Block]:
    out: list[Block] = []
    for b in blocks:
        out += _flat(b.blocks) if isinstance(b, Row) else [b]
    return out


def _cell_html(cell: Union[str, TableCell], tag: str = "td") -> str:
    """A cell; numbers (and "—") right-aligned, text left-aligned."""
    text = _text_of(cell)
    key = (f' data-metric="{html.escape(cell.key)}"'
           if isinstance(cell, TableCell) and cell.key else "")
    num = ' class="num"' if tag == "td" and _NUMERIC.match(text) else ""
    return f"<{tag}{key}{num}>{html.escape(text)}</{tag}>"


def _inline(text: str) -> str:
    """Text as HTML, with Markdown's inline code (`hierarl report DIR`) as <code>: the page
    shows what the Markdown file means, never its backticks."""
    return re.sub(r"`([^`\n]+)`", r"<code>\1</code>", html.escape(text))


def _link(text: str, anchor: str | None) -> str:
    body = _inline(text)
    return f'<a href="#{html.escape(anchor)}">{body}</a>' if anchor else body


def _html_blocks(blocks: Sequence[Block], sections: Sequence[Text]) -> list[str]:
    out = []
    for b in blocks:
        if isinstance(b, Row):
            out += ['<div class="row">', *_html_blocks(b.blocks, sections), "</div>"]
        elif isinstance(b, Table):
            out.append(f"<table><caption>{_inline(b.caption)}</caption><tr>"
                       + "".join(_cell_html(h, "th") for h in b.columns) + "</tr>")
            out += ["<tr>" + "".join(map(_cell_html, row)) + "</tr>" for row in b.rows]
            out.append("</table>")
        elif isinstance(b, Figure):
            out.append(f'<figure id="{b.name}">{b.svg}<figcaption>{_inline(b.caption)}'
                       f"</figcaption></figure>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_link(*_item(i))}</li>" for i in b.items)
                       + "</ul>")
        elif isinstance(b, Contents):
            out.append('<nav class="toc"><ul>' + "".join(
                f"<li>{_link(h.text, anchor_of(h))}</li>" for h in sections) + "</ul></nav>")
        elif b.kind == "pre":
            out.append(f"<pre>{html.escape(b.text)}</pre>")
        else:
            cls = ' class="meta"' if b.kind == "p" and b.text.startswith("World:") else ""
            anchor = f' id="{html.escape(anchor_of(b))}"' if b.kind == "h2" else ""
            out.append(f"<{b.kind}{anchor}{cls}>{_inline(b.text)}</{b.kind}>")
    return out


def _item(item: Any) -> tuple[str, str | None]:
    return (item, None) if isinstance(item, str) else (item[0], item[1])


_MD_SPECIAL = re.compile(r"([\\`*_<>|\[\]])")


def _md_cell(cell: Union[str, TableCell]) -> str:
    """A cell as Markdown text: every character Markdown would read as formatting, a link or
    HTML (a label such as `<b>x</b>` or `a|b` is the user's text) escaped."""
    return _MD_SPECIAL.sub(r"\\\1", _text_of(cell))


def _markdown(blocks: Sequence[Block], figure_dir: Path | None,
              sections: Sequence[Text]) -> str:
    def link(text: str, anchor: str | None) -> str:
        return f"[{text}](#{anchor})" if anchor else text

    out = []
    for b in blocks:
        if isinstance(b, Row):
            out.append(_markdown(b.blocks, figure_dir, sections))
        elif isinstance(b, Table):
            out += [f"**{b.caption}**", "", "| " + " | ".join(map(_md_cell, b.columns)) + " |",
                    "|" + "---|" * len(b.columns)]
            out += ["| " + " | ".join(map(_md_cell, row)) + " |" for row in b.rows]
        elif isinstance(b, Figure):
            if figure_dir is None:
                out.append(f"*Figure: {b.caption}*")
            else:
                write_atomic(figure_dir / f"{b.name}.svg", b.svg)
                out.append(f"![{b.caption}]({figure_dir.name}/{b.name}.svg)")
        elif isinstance(b, Bullets):
            out += [f"- {link(*_item(i))}" for i in b.items]
        elif isinstance(b, Contents):
            out += ["**Contents**", ""] + [f"- {link(h.text, anchor_of(h))}" for h in sections]
        elif b.kind == "pre":
            out += ["```", b.text, "```"]
        elif b.kind == "h2":  # an explicit anchor, so the links work in any Markdown viewer
            out.append(f'<a id="{anchor_of(b)}"></a>\n\n## {b.text}')
        else:
            prefix = {"h1": "# ", "h3": "### "}.get(b.kind, "")
            out.append(prefix + b.text)
        out.append("")
    return "\n".join(out)


def _print_blocks(blocks: Sequence[Block], console: Any) -> None:
    # every string as rich Text: a label such as "[/]" is the user's text, never markup
    from rich.table import Table as RichTable
    from rich.text import Text as RichText

    for b in blocks:
        if isinstance(b, Row):
            _print_blocks(b.blocks, console)
        elif isinstance(b, Table):
            table = RichTable(title=RichText(b.caption), title_justify="left")
            for i, column in enumerate(b.columns):
                table.add_column(RichText(column), justify="left" if i == 0 else "right")
            for row in b.rows:
                table.add_row(*(RichText(_text_of(cell)) for cell in row))
            console.print(table)
        elif isinstance(b, Figure):
            console.print(f"[figure: {b.caption}]", markup=False, highlight=False)
        elif isinstance(b, Bullets):
            for item in b.items:
                console.print(f"- {_item(item)[0]}", markup=False, highlight=False)
        elif isinstance(b, Contents):
            continue  # a terminal scrolls; it has no links to follow
        elif b.kind in ("h1", "h2", "h3"):
            console.rule(RichText(b.text), align="left",
                         characters="=" if b.kind == "h1" else "-")
        else:
            console.print(b.text, markup=False, highlight=False)


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:1em 0;font-size:.9em}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:left;vertical-align:top}
td.num{text-align:right;white-space:nowrap}th{background:#f2f2f2}
.row{display:flex;gap:1.5em;align-items:flex-start;flex-wrap:wrap}.row pre{flex:1;min-width:28em;white-space:pre-wrap}
figure{margin:1em 0;display:inline-block;vertical-align:top;max-width:100%}
figure svg{max-width:100%;height:auto}figcaption{font-size:.85em;color:#555;max-width:60em}
code{background:#f2f2f2;padding:0 .2em;border-radius:3px;font-size:.92em}
pre{background:#f7f7f7;border:1px solid #ddd;padding:.8em;overflow-x:auto;font-size:.8em}
.meta{color:#555}
nav.toc{border:1px solid #ddd;background:#fafafa;padding:.4em 1em;display:inline-block}
nav.toc ul{margin:.2em 0;padding-left:1.2em}
"""

"""The chapters read as a textbook: no code line wider than the page's column."""

from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
WIDTH = 88  # what the theme's column shows without scrolling sideways
# book/exercises/*.md are written by tools.exercises from the masters in exercises/.
CHAPTERS = sorted(p for p in BOOK.rglob("*.md") if "exercises" not in p.parts
                  and not any(part.startswith("_") for part in p.parts))


def code_lines(text):
    """(line number, line) of every line inside a ```{code-cell} block of a MyST page."""
    inside = False
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith("```{code-cell}"):
            inside = True
        elif inside and line.startswith("```"):
            inside = False
        elif inside:
            yield number, line


def wide_lines(text, width=WIDTH):
    return [(n, len(line)) for n, line in code_lines(text) if len(line) > width]


def test_the_width_check_sees_a_wide_line_and_only_inside_code():
    page = ("# t\n\n" + "x" * 120 + "\n\n```{code-cell} ipython3\n:tags: [hide-input]\n"
            + "y = 1  # " + "z" * 80 + "\nok = 1\n```\n\n" + "w" * 120 + "\n")
    assert wide_lines(page) == [(7, 89)]
    assert wide_lines(page.replace("z" * 80, "z" * 79)) == []


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: str(p.relative_to(BOOK)))
def test_no_code_line_is_wider_than_the_column(chapter):
    wide = wide_lines(chapter.read_text())
    assert not wide, f"{len(wide)} code lines wider than {WIDTH} (line, width): {wide[:10]}"

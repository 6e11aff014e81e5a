"""The chapters read as a textbook: no code line wider than the page's column."""

from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
WIDTH = 88  # what the theme's column shows without scrolling sideways
# The exercises' pages (book/exercises/exNN_*.md) are written by tools.exercises from the
# masters in exercises/; they are pages of the book like the others, and a wide line in one is
# fixed in its master (tests/test_exercises.py keeps the pages up to date with the masters).
CHAPTERS = sorted(p for p in BOOK.rglob("*.md")
                  if not any(part.startswith("_") for part in p.parts))
EXERCISE_PAGES = sorted((BOOK / "exercises").glob("ex[0-9][0-9]_*.md"))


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


def test_the_exercise_pages_are_checked_too():
    assert len(EXERCISE_PAGES) >= 30 and set(EXERCISE_PAGES) <= set(CHAPTERS)


def test_the_width_check_sees_a_wide_line_and_only_inside_code():
    page = ("# t\n\n" + "x" * 120 + "\n\n```{code-cell} ipython3\n:tags: [hide-input]\n"
            + "y = 1  # " + "z" * 80 + "\nok = 1\n```\n\n" + "w" * 120 + "\n")
    assert wide_lines(page) == [(7, 89)]
    assert wide_lines(page.replace("z" * 80, "z" * 79)) == []


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: str(p.relative_to(BOOK)))
def test_no_code_line_is_wider_than_the_column(chapter):
    wide = wide_lines(chapter.read_text())
    assert not wide, f"{len(wide)} code lines wider than {WIDTH} (line, width): {wide[:10]}"

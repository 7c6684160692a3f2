"""The progress display: on a terminal only, cleared when done."""

import io

from usd_hairfield.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_draws_on_a_terminal_and_clears_its_line():
    screen = Terminal()
    with Progress(4, "growing", stream=screen) as bar:
        for _ in range(4):
            bar.advance()
    text = screen.getvalue()
    assert "growing [" in text and "100.0%" in text
    assert text.endswith("\r")  # the line is wiped at the end, leaving the cursor at its start


def test_progress_is_silent_when_piped_or_disabled():
    piped = io.StringIO()
    with Progress(4, "growing", stream=piped) as bar:
        bar.advance(4)
    assert piped.getvalue() == ""
    screen = Terminal()
    with Progress(4, "growing", stream=screen, enabled=False) as bar:
        bar.advance(4)
    assert screen.getvalue() == ""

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
    *frames, wipe, after = screen.getvalue().split("\r")[1:]
    # The first step always draws; later ones within 0.1 s may be skipped, the last one never is.
    assert frames[0] == "growing [" + "#" * 7 + " " * 23 + "]  25.0%"
    assert frames[-1] == "growing [" + "#" * 30 + "] 100.0%"
    shares = [float(frame.rsplit(" ", 1)[-1].rstrip("%")) for frame in frames]
    assert shares == sorted(shares) and all(len(frame) == len(frames[-1]) for frame in frames)
    # The line is wiped with spaces covering the longest frame, leaving the cursor at its start.
    assert set(wipe) == {" "} and len(wipe) >= len(frames[-1]) and after == ""


def test_progress_is_silent_when_piped_or_disabled():
    piped = io.StringIO()
    with Progress(4, "growing", stream=piped) as bar:
        bar.advance(4)
    assert piped.getvalue() == ""
    screen = Terminal()
    with Progress(4, "growing", stream=screen, enabled=False) as bar:
        bar.advance(4)
    assert screen.getvalue() == ""

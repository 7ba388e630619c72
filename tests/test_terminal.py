"""The long runs' progress bar: on stderr when it is a terminal, silent otherwise."""

import io
import sys

from qpik.terminal import progress_bar


def test_silent_when_stderr_is_not_a_terminal(monkeypatch):
    fake = io.StringIO()  # StringIO.isatty() is False
    monkeypatch.setattr(sys, "stderr", fake)
    bar = progress_bar(10, "tick")
    bar.update(10)
    bar.close()
    assert bar.disable and fake.getvalue() == ""


def test_drawn_when_stderr_is_a_terminal(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    fake = Terminal()
    monkeypatch.setattr(sys, "stderr", fake)
    bar = progress_bar(4, "tick", desc="compare")
    bar.update(4)
    bar.close()
    assert "compare" in fake.getvalue() and "tick" in fake.getvalue()

"""CLI progress: a bar that redraws on a terminal, one line per stage otherwise."""

import io

from prepare._progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_once_per_stage():
    out = io.StringIO()
    show = Progress("job 3", out)
    for f, stage in [
        (0.0, "queued"),
        (0.1, "fold 1 of 5"),
        (0.2, "fold 1 of 5"),
        (0.3, "fold 2 of 5"),
    ]:
        show(f, stage)
    show.close()
    lines = out.getvalue().splitlines()
    assert [x.split(" (")[0] for x in lines] == [
        "job 3: 0% queued",
        "job 3: 10% fold 1 of 5",
        "job 3: 30% fold 2 of 5",
    ]
    assert all(x.endswith(" s)") for x in lines)


def test_a_bar_on_a_terminal():
    out = Terminal()
    show = Progress("simulate", out)
    show(0.5, "piece 1 of 2")
    show(2.0, "done")  # clamped to 100%
    show.close()
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n")
    assert "[" + "#" * 14 + " " * 14 + "]  50%" in text and "100%" in text


def test_quiet_until_the_delay():
    out = io.StringIO()
    show = Progress("ingest", out, delay_s=60)
    show(0.5, "decoding")
    show.close()
    assert out.getvalue() == ""

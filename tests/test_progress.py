"""Progress without a terminal: a line every few seconds on stderr, none in between."""

import io

from robustvt.cli import LineProgress, _progress


def test_a_line_every_few_seconds_with_counts():
    now = [0.0]
    out = io.StringIO()
    bar = LineProgress("sweep", every=5.0, stream=out)
    bar._clock = lambda: now[0]
    bar.start = bar._last = 0.0
    with bar:
        bar.total = 120
        for _ in range(12):  # one trial per second for 12 s
            now[0] += 1.0
            bar.update(10)
    lines = out.getvalue().splitlines()
    assert lines == [
        "robustvt sweep: 50/120 (42%) 5 s",
        "robustvt sweep: 100/120 (83%) 10 s",
        "robustvt sweep: 120/120 (100%) 12 s, done",
    ]


def test_a_new_stage_is_said_at_once():
    out = io.StringIO()
    bar = LineProgress("run", every=5.0, stream=out)
    bar.set_description_str("gain design")
    assert out.getvalue().startswith("robustvt run: gain design")


def test_without_a_terminal_the_commands_log_lines():
    assert isinstance(_progress("cm"), LineProgress)  # pytest captures stderr: no TTY

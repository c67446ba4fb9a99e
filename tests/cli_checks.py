"""The CLI's error format, checked once for every test module that runs the CLI."""


def one_line_error(capsys, *needles) -> str:
    """A CLI error is one line on stderr, no traceback, naming each of ``needles``; that line."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]

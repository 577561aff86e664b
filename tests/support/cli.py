"""Running the CLI in-process as a user would, for tests: the exit code and what it printed."""

from __future__ import annotations

from tyrefit.cli import main


def run(args, capsys) -> tuple[int, str, str]:
    """``tyrefit ARGS`` in this process: (exit code, stdout, stderr)."""
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> str:
    """The one non-empty line of ``err`` (a refusal prints one line and no traceback)."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]

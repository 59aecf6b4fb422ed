"""Running the ``modman`` command line in-process, as the console script does."""

from __future__ import annotations

import pytest

from modman.cli import main


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``modman ARGS``: ``(exit status, stdout, stderr)``."""
    with pytest.raises(SystemExit) as info:
        main(list(args))
    out, err = capsys.readouterr()
    code = info.value.code
    return (code if isinstance(code, int) else 0), out, err

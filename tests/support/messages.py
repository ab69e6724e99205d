"""How a refused command must look to its user: the exit status, one line on stderr naming what
was wrong, no traceback and no numpy warning."""
from __future__ import annotations

import subprocess


def one_clear_line(r: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """The exit status `code`, one line on stderr with every word of `words`, no traceback, no
    RuntimeWarning; returns the line."""
    assert r.returncode == code, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr and "RuntimeWarning" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]

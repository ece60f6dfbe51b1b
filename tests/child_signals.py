"""For tests that send SIGINT to a child process (imported as a plain module, like
fuzz_requests.py)."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """In the child before exec: SIGINT back to its default, as in an interactive shell.

    A test run started as a background job of a script inherits SIGINT ignored, and Python
    then installs no KeyboardInterrupt handler, so a Ctrl-C sent to the child would go
    unnoticed.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)

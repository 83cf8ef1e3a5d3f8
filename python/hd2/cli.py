"""The ``hd2`` command that ``pip install`` puts on the PATH: the cargo binary's CLI, run in
process through the native module (``hd2 --help`` lists the subcommands); ``hd2 symbolic …``
dispatches to ``python -m hd2.symbolic …``."""

from __future__ import annotations

import signal
import sys
from typing import Optional, Sequence

from ._hd2 import cli_main

__all__ = ["main"]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs ``hd2`` with ``argv`` (default: this process's arguments) and exits with its status."""
    args = ["hd2", *(sys.argv[1:] if argv is None else argv)]
    if len(args) > 1 and args[1] == "symbolic":
        # `hd2 symbolic …` is `python -m hd2.symbolic …` (needs the `symbolic` extra: SymPy).
        try:
            from .symbolic.__main__ import main as symbolic_main
        except ImportError as e:
            print(f"error: {e}", file=sys.stderr)
            raise SystemExit(2) from None
        raise SystemExit(symbolic_main(args[2:]))
    sys.stdout.flush()
    # This process is the command: SIGTERM and SIGHUP stop the run as Ctrl-C does (it finishes
    # its files and exits 130), as in the cargo binary. The handlers are Python's, set only for
    # the length of the call and restored after it.
    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    for s in saved:
        signal.signal(s, stop)
    try:
        code = cli_main(args)
    except KeyboardInterrupt:
        code = 130
    finally:
        for s, handler in saved.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
    raise SystemExit(code)


if __name__ == "__main__":  # python -m hd2.cli
    main()

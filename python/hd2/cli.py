"""The ``hd2`` command that ``pip install`` puts on the PATH: the cargo binary's CLI, run in
process through the native module (``hd2 --help`` lists the subcommands); ``hd2 symbolic …``
dispatches to ``python -m hd2.symbolic …``."""

from __future__ import annotations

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
    code = cli_main(args)
    raise SystemExit(code)


if __name__ == "__main__":  # python -m hd2.cli
    main()

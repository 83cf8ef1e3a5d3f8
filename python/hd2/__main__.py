"""``python -m hd2 …``: the ``hd2`` command (``hd2.cli.main``), for environments where the
console script is not on the PATH."""

from .cli import main

if __name__ == "__main__":
    main()

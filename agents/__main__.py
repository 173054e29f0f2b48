"""``python -m agents <subcommand> ...``: the command line of :mod:`agents.cli`, as ``python train.py`` and ``quav``.

The only module besides ``train.py`` that imports :mod:`agents.cli`; worker processes (spawned for ``--jobs``)
import the library modules by name, never this one.
"""

from agents.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

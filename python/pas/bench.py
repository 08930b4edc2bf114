"""``python -m pas.bench``: the command line of :mod:`pas.eval.bench`."""

from pas.cli import run
from pas.eval.bench import main

if __name__ == "__main__":
    run(main, "pas.bench")

"""``python -m pas.collisions``: the command line of :mod:`pas.eval.collisions`."""

from pas.cli import run
from pas.eval.collisions import main

if __name__ == "__main__":
    run(main, "pas.collisions")

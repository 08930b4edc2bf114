"""``python -m pas.curves``: the command line of :mod:`pas.eval.curves`."""

from pas.cli import run
from pas.eval.curves import main

if __name__ == "__main__":
    run(main, "pas.curves")

"""``python -m pas.select``: the command line of :mod:`pas.learn.select`."""

from pas.cli import run
from pas.learn.select import main

if __name__ == "__main__":
    run(main, "pas.select")

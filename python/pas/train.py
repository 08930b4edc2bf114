"""``python -m pas.train``: the command line of :mod:`pas.learn.train`."""

from pas.cli import run
from pas.learn.train import main

if __name__ == "__main__":
    run(main, "pas.train")

"""``python -m pas.replay``: the command line of :mod:`pas.deploy.replay`."""

from pas.cli import run
from pas.deploy.replay import main

if __name__ == "__main__":
    run(main, "pas.replay")

"""``python -m pas.export``: the command line of :mod:`pas.deploy.export`."""

from pas.cli import run
from pas.deploy.export import main

if __name__ == "__main__":
    run(main, "pas.export")

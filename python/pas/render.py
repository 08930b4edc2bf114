"""``python -m pas.render``: the command line of :mod:`pas.eval.render`."""

from pas.cli import run
from pas.eval.render import main

if __name__ == "__main__":
    run(main, "pas.render")

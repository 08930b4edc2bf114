"""``python -m pas.paper_table``: the command line of :mod:`pas.eval.paper_table`."""

from pas.cli import run
from pas.eval.paper_table import main

if __name__ == "__main__":
    run(main, "pas.paper_table")

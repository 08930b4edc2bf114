"""``python -m pas.pretrain``: the command line of :mod:`pas.learn.pretrain`."""

from pas.cli import run
from pas.learn.pretrain import main

if __name__ == "__main__":
    run(main, "pas.pretrain")

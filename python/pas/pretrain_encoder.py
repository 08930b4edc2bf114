"""``python -m pas.pretrain_encoder``: the command line of :mod:`pas.learn.pretrain_encoder`."""

from pas.cli import run
from pas.learn.pretrain_encoder import main

if __name__ == "__main__":
    run(main, "pas.pretrain_encoder")

"""``python -m pas.infer``: the command line of :mod:`pas.deploy.infer`."""

from pas.cli import run
from pas.deploy.infer import main

if __name__ == "__main__":
    run(main, "pas.infer")

"""``python -m pas.lcm_tools``: the command line of :mod:`pas.deploy.lcm_tools`."""

from pas.cli import run
from pas.deploy.lcm_tools import main

if __name__ == "__main__":
    run(main, "pas.lcm_tools")

"""``python -m pas.config --markdown``: print the configuration reference (docs/configuration.md)."""

from __future__ import annotations

import argparse
import sys

from pas.config.reference import markdown_reference


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pas.config", description=__doc__)
    parser.add_argument("--markdown", action="store_true", required=True,
                        help="print every field of the schema as a markdown reference")
    parser.parse_args(argv)
    sys.stdout.write(markdown_reference())
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Options that several commands share, so that they read and behave the same everywhere."""

from __future__ import annotations

import argparse


def add_vehicle_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--vehicle FILE`` option every model-based command shares."""
    parser.add_argument("--vehicle", metavar="FILE", default=None,
                        help="vehicle file (YAML); default: the shipped ODIN")


def add_out_argument(parser: argparse.ArgumentParser, default: str | None, what: str = "results") -> None:
    """The ``--out DIR`` option."""
    parser.add_argument("--out", metavar="DIR", default=default,
                        help=f"directory for the {what}" + (f" (default: {default})" if default else ""))

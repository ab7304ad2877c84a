"""Subcommands of odin-ocp, one module each (see odin_ocp.cli)."""

"""Subcommand handlers of the ``ddpi-mav`` CLI (see :mod:`ddpi_mav.cli`)."""

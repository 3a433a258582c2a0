"""One module per ``pdr`` subcommand (see :mod:`pdr.cli`)."""

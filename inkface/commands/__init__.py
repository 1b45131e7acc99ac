"""The ``inkface`` subcommands: thin shells that parse options and compose sender,
receiver and protocol."""

"""The handlers of the ``grains-lite`` subcommands, one module each (:mod:`grains_lite.cli`
parses the arguments and imports only the handler it needs). Each :func:`run` checks nothing
that the parser has not already checked, calls the library and prints its summary."""

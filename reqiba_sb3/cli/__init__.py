"""The ``reqiba`` command: the only argparse of the package. :mod:`~reqiba_sb3.cli.main` dispatches, one
module per subcommand builds its arguments and runs it, :mod:`~reqiba_sb3.cli.args` holds what they share."""

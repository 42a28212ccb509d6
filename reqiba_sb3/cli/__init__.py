"""The command line: the only argparse of the package.

- ``reqiba`` (:mod:`~reqiba_sb3.cli.main`): one module per subcommand (:mod:`~reqiba_sb3.cli.train`,
  :mod:`~reqiba_sb3.cli.evaluate`, :mod:`~reqiba_sb3.cli.sweep`, :mod:`~reqiba_sb3.cli.demo`,
  :mod:`~reqiba_sb3.cli.appendix`, :mod:`~reqiba_sb3.cli.ipnn_dataset`, :mod:`~reqiba_sb3.cli.ipnn_train`,
  :mod:`~reqiba_sb3.cli.prior_train`), each with ``add_arguments(parser)`` and ``run(args)``;
  :mod:`~reqiba_sb3.cli.args` holds what they share.
- ``python -m reqiba_sb3.cli.<name>``: the maintainers' report and regeneration tools (``lookahead_report``,
  ``candidate_table``, ``claim_metrics``, ``paired_table``, ``demo_models``, ``ipnn``).
"""

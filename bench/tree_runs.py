"""Run a Python snippet under one source tree's ``reqiba_sb3`` (the benches that compare two trees).

``python -c`` puts its working directory first on ``sys.path``, before ``PYTHONPATH``: a snippet started from
a checkout would import that checkout's package whatever tree it was meant for. :func:`run_in_tree` runs
the snippet in the tree with ``PYTHONPATH=<tree>`` and, before the snippet, checks that ``reqiba_sb3`` is
imported from the tree (else the run fails, naming where it came from).
"""

from __future__ import annotations

import os
import subprocess
import sys

#: Run before the snippet: ``sys.argv[1]`` is the tree, then removed (the snippet sees its own arguments).
_CHECK_TREE = r"""
import os as _os, sys as _sys
import reqiba_sb3 as _package
_tree = _os.path.realpath(_sys.argv.pop(1))
if not _os.path.realpath(_package.__file__).startswith(_tree + _os.sep):
    raise SystemExit(f"imported reqiba_sb3 from {_package.__file__}, not from the tree {_tree}")
del _os, _sys, _package, _tree
"""


def run_in_tree(tree: str, snippet: str, args: list[str], check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run ``python -c snippet *args`` in ``tree`` with ``PYTHONPATH=tree``, checking where the package comes from.

    :param tree: a source tree (its ``reqiba_sb3`` is the one imported).
    :param snippet: the Python code.
    :param args: its arguments (``sys.argv[1:]`` in the snippet).
    :param check: raise ``RuntimeError`` with the end of the run's stderr when it fails.
    :return: the finished run, stdout and stderr as text.
    """
    env = {**os.environ, "PYTHONPATH": tree}
    argv = [sys.executable, "-c", _CHECK_TREE + snippet, tree, *args]
    done = subprocess.run(argv, env=env, cwd=tree, capture_output=True, text=True, check=False)
    if check and done.returncode:
        raise RuntimeError(f"the snippet failed under {tree}:\n{done.stderr[-3000:]}")
    return done

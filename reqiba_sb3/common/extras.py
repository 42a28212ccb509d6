"""The optional extras of ``reqiba-sb3`` (``pip install 'reqiba-sb3[NAME]'``) and the one-line error of a
missing one.

=========  ==========================================  ============================================
extra      what needs it                               modules
=========  ==========================================  ============================================
``zoo``    ``python -m reqiba_sb3.zoo`` (rl-zoo3)      ``rl_zoo3``
``ray``    ``reqiba sweep --backend ray``              ``ray``
``fleet``  ``reqiba train --fleet N`` and the like     ``pettingzoo``, ``supersuit``
``docs``   ``make docs`` (the documentation site)      ``mkdocs``, ``material``, ``mkdocstrings``
``dev``    the test suite, ``make lint``               ``pytest``, ``hypothesis``, ``sybil``, ``mypy``
=========  ==========================================  ============================================
"""

from __future__ import annotations

import importlib
from types import ModuleType

from reqiba_sb3.common.errors import ReqibaExtraError

#: extra -> the modules it provides (checked by tests/test_packaging.py against pyproject.toml).
EXTRAS: dict[str, tuple[str, ...]] = {
    "zoo": ("rl_zoo3",),
    "ray": ("ray",),
    "fleet": ("pettingzoo", "supersuit"),
    "docs": ("mkdocs", "material", "mkdocstrings"),
    "dev": ("pytest", "hypothesis", "sybil", "mypy"),
}


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module``, or raise a one-line :class:`ReqibaExtraError` naming ``feature`` and ``extra``.

    :param module: the module to import (``"rl_zoo3"``).
    :param extra: the extra that installs it (a key of :data:`EXTRAS`).
    :param feature: what needs it, for the message (``"python -m reqiba_sb3.zoo"``).
    :raises ReqibaExtraError: the module cannot be imported.
    """
    if extra not in EXTRAS:
        raise ValueError(f"extra={extra!r} is unknown: allowed {sorted(EXTRAS)}")
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ReqibaExtraError(
            f"{feature} needs the {extra!r} extra ({module} could not be imported: {err}): "
            f"pip install 'reqiba-sb3[{extra}]'"
        ) from err

"""The paper's Appendix: LoS probability, analytic SINR CDF under Nakagami-m fading, and their checks.

NumPy/SciPy only (no torch). See ``docs/results/sinr_cdf.md``.
"""

from reqiba_sb3.analysis.los import los_probability
from reqiba_sb3.analysis.monte_carlo import empirical_cdf, sample_sinr
from reqiba_sb3.analysis.sinr_cdf import MAX_SHAPE, Quadrature, coverage_probability, sinr_cdf

__all__ = [
    "MAX_SHAPE",
    "Quadrature",
    "coverage_probability",
    "empirical_cdf",
    "los_probability",
    "sample_sinr",
    "sinr_cdf",
]

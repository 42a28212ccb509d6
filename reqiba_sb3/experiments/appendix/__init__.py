"""The paper's Appendix checked and measured (``reqiba appendix``): computing the results, their plots and the
report's text."""

"""Reproduction of the paper's section 4 results (data, figures, report)."""

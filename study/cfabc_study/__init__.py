"""The CFABC paper's experiment, driven through the packaged FMI 2.0 FMUs.

``python -m cfabc_study paper`` runs passive, CBC (equal and high gains, plus
the gain that holds ride height as well as CFABC), CFABC and CFABC with LESO
compensation over several road seeds, and writes the table, the figures and
``docs/results.md``.
"""

__version__ = "0.1.0"

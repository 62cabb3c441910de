"""Reporting: the paper's claims as data and their verdicts, figures, result files with their
manifests, and the reproduction report."""

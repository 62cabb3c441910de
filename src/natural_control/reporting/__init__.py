"""Reporting: the paper's claims as data and their verdicts, figures, result files with their
manifests, the reproduction report, and the HTML page it and the scorecard's card are written in.
"""

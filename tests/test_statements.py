"""Every number the paper states is accounted for: a claim, a statement ``unchecked.csv`` gives a
reason for, a paper-scale setting, or one of ``NOT_STATEMENTS``."""

import json
import re
from pathlib import Path

import pytest

from natural_control.engine.registry import EXPERIMENTS
from natural_control.reporting.unchecked import UNCHECKED

from .paper_numbers import PAPER_NUMBERS

PAPER = Path(__file__).resolve().parents[2] / "shared" / "paper" / "optimal-control-natural-images.tex"
NOT_STATEMENTS = {
    "4000": "Figure 8's inset shows the starts indexed 4000 to 4050: a choice of display",
    "4050": "Figure 8's inset shows the starts indexed 4000 to 4050: a choice of display",
}


def numbers_of_the_paper(tex: str) -> set[str]:
    """The numbers of two digits or more in the paper's text, as ``PAPER_NUMBERS`` was made."""
    body = tex[tex.find("\\begin{document}") :]
    body = re.sub(r"(?<!\\)%.*", "", body)
    body = re.sub(r"\\begin\{tikzpicture\}.*?\\end\{tikzpicture\}", "", body, flags=re.S)
    body = re.sub(r"\\includegraphics\[[^\]]*\]\{[^}]*\}", "", body)
    body = re.sub(r"\\(cite[tp]?|ref|label|eqref|begin|end|bibitem|bibliography\w*)\{[^}]*\}", "", body)
    return {n for n in re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?![\w])", body) if len(n.replace(".", "")) >= 2}


def accounted() -> str:
    """The text every number may be found in: the claims (text, the paper's value, note), the unchecked
    statements and every experiment's paper-scale settings."""
    parts = [statement for _, statement, _ in UNCHECKED]
    for experiment in EXPERIMENTS.values():
        parts += [text for c in experiment.claims for text in (c.text, str(c.paper), c.note)]
        parts.append(json.dumps(experiment.settings["paper"]))
    return "\n".join(parts)


def test_every_number_of_the_paper_is_a_claim_an_unchecked_statement_or_a_setting():
    text = accounted()
    missing = {
        n: where
        for n, where in PAPER_NUMBERS.items()
        if n not in NOT_STATEMENTS and not re.search(rf"(?<![\w.]){re.escape(n)}(?![\w])", text)
    }
    assert missing == {}


@pytest.mark.skipif(not PAPER.exists(), reason="the paper's LaTeX is not beside this checkout")
def test_the_list_holds_every_number_of_the_paper():
    assert numbers_of_the_paper(PAPER.read_text()) == set(PAPER_NUMBERS)

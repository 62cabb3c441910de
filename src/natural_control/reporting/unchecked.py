"""The paper's checkable statements that no claim checks, each with the reason: with the claims they
account for every number the paper states (``tests/test_statements.py``). ``reproduce`` writes them to ``unchecked.csv`` and
the report lists them after the claims.
"""

from __future__ import annotations

COLUMNS = ["where", "statement", "reason"]
UNCHECKED: tuple[tuple[str, str, str], ...] = (
    (
        "Abstract",
        'an overcomplete sparse code solves a task "orders of magnitude larger" than complete codes can',
        "no baseline is given for the ratio; its two ends are claims (whitened optimal at 243 states in Figure 7, "
        "sparse-x64 at 21675)",
    ),
    (
        "Sec. 1",
        "the statistical properties of natural images distinguish them from artificial images, and the method "
        "exploits them",
        "no run compares natural with artificial images as such; the paper-scale source here is a dead-leaves "
        "image, not a photograph",
    ),
    (
        "Sec. 1",
        'a sparse code is "efficient": a low bit-rate (low entropy) representation',
        "'efficient' is not defined as a threshold on any measure; entropy is not measured, sparsity is "
        "(mechanism.csv's zero_fraction, small_fraction, hoyer and kurtosis per code)",
    ),
    (
        "Sec. 1; Sec. 5",
        'an overcomplete sparse code increases the learning rate and the storage capacity, both "by orders of '
        'magnitude"',
        "learning rate is not defined precisely enough to measure; capacity and LSQR iterations are claims "
        "(iterations, capacity)",
    ),
    (
        "Sec. 1; Sec. 4.2; Sec. 5",
        "a sparse code favourably conditions the Hessian and decorrelates pixels, so that design-matrix columns "
        "are closer to orthogonal and LSQR needs fewer iterations",
        "an explanation; its parts are measured, not claimed: condition numbers (mechanism.csv's condition, "
        "table1-images' acond_mean), rank and iterations (mechanism, iterations); column angles are not measured",
    ),
    (
        "Sec. 1",
        "an overcomplete sparse code gives the most efficient image representation of the approaches compared",
        "not defined precisely enough to measure; the mechanism claims find a random linear mosaic code stores "
        "as many values",
    ),
    (
        "Sec. 3, Proposition 1",
        "a state can be described by i or phi(i), each a sufficient statistic, provided each image patch is unique",
        "a proposition, not a measurement; every run checks its premise (distinct patches) before any work",
    ),
    (
        "Sec. 4.1",
        "results use 48 Geisler-Perry images cropped to 2844 x 2844; iteration counts are averages over 48 trials",
        "the 48 images are not available; runs use the photographs bundled with scikit-image or a seeded "
        "dead-leaves image",
    ),
    (
        "Sec. 4.1",
        "a = 19 is the patch side with the most patches for which a x64 code is overcomplete, giving 22201 patches "
        "of 361 pixels",
        "arithmetic of the setup, not a result; the package refuses state counts an image cannot hold",
    ),
    (
        "Sec. 4.1",
        "whitening does not generalise to overcomplete codes",
        "a statement about the method; no overcomplete whitening is attempted",
    ),
    (
        "Sec. 4.2",
        "the number of weights determines storage capacity, which grows only with the number of inputs and weights",
        "a bound (rank at most the number of weights), not a measurement; the mechanism claims test capacity "
        "against rank",
    ),
    (
        "Sec. 4.2",
        "training used Matlab's lsqr on an Nvidia GPU",
        "about the published code and its hardware, which are not run here (the package has its own LSQR)",
    ),
    (
        "Figures 3 and 4",
        "the whole curves of LSQR iterations against stored count for each representation",
        "only the points the text names are claims; the curves are drawn from this run's images, not the 48",
    ),
    (
        "Sec. 4.2, after Table 1",
        "21675 states is the limit: 22201 patches at most, and the next benchmark has 22707 states",
        "arithmetic of the setup; the package refuses the larger count for lack of patches",
    ),
    (
        "Sec. 4.2, after Table 1",
        "x4's Hessian is ill-conditioned near its limit and so needs more iterations",
        "an explanation; which code is closest to its limit is claimed (capacity, by ratio and by difference), "
        "the condition estimate is reported (table1-images' acond_mean) but not claimed against it",
    ),
    (
        "Sec. 4.4",
        "every start with one positive and one non-negative coordinate eventually reaches the stationary policies",
        "reaching the cycle is not measured from every start; that greedy is suboptimal from all of them is a claim",
    ),
    (
        "Sec. 4.4, Figure 6",
        "a stationary policy is reached only once the tracker is within a distance of one of the target",
        "not measured; the figure's curves are claims only through the top pair",
    ),
    (
        "Sec. 4.4",
        "from starts with both coordinates negative the tracker can never catch up with the target",
        "reachability is not measured; that greedy is optimal from all those starts is a claim",
    ),
    (
        "Sec. 4.5",
        "the argument that the tracker reaches the target within 126 periods holds approximately at p = 0.4",
        "'approximately' is not defined; the p = 0 bound of 126 periods is a claim",
    ),
    (
        "Sec. 4.6",
        "training only on the greedy-suboptimal starts would fail because the optimal policy visits states "
        "outside them",
        "no run trains on that set and the visited states are not recorded",
    ),
    (
        "Sec. 4.6",
        "the states with a non-negative coordinate are independent of those with the tracker behind and to the "
        "left of the target",
        "'independent' is not defined precisely; the generalisation claims test training on that partition",
    ),
    (
        "Sec. 5",
        "a sparse code gives general-purpose features for any image set, simpler to train and smaller than a "
        "typical deep network",
        "not measured; the deep-baseline experiment compares one DQN, not a typical deep network's size",
    ),
    (
        "Sec. 5",
        "training takes O(mn(d t1 + N t2)) operations and t1, t2 are not excessive until n approaches m",
        "'not excessive' is not defined; the sparse-coding iterations t1 are not reported",
    ),
    (
        "Sec. 5",
        "the model needs memory for only m(d + 1) weights",
        "a count by derivation, not measured; fitted value iteration keeps one weight vector per period",
    ),
    (
        "Appendix A1, Figure 10",
        "the optimal tracker pays a small cost to move up, then reaches the target moving diagonally left or right",
        "a description of a figure; the text, the caption and the control set name different moves",
    ),
    (
        "Appendix A1",
        "the cost per time period is the distance between the tracker and the target",
        "a word, not a measurement: the formula beside it, ||a_1||_2^2, is the squared distance, which the task "
        "and every claim's costs use",
    ),
    (
        "Appendix A1",
        "the regular expression r* U (sdr)* generates every string of the target's language",
        "a formal-language statement, not measured; for 0 < p < 1 the chain also emits strings such as the "
        "paper's own example, which the expression does not generate",
    ),
    (
        "Appendix A1",
        "a target starting at (2,1) stays at (2,1), then moves to (3,2) and (3,3) under sdr",
        "an example of the dynamics; the task's own tests check its moves",
    ),
    (
        "Appendix A1",
        'a typical sequence of twelve target moves looks like "sdrrsdrrrrsdr"',
        "an illustration, not measurable (the string has thirteen symbols)",
    ),
    (
        "Appendix A1",
        "the target's moves must be restricted to T, or too much uncertainty builds up for good optimal policies",
        "not tested: no run uses the full move set, and 'good' is not defined",
    ),
    (
        "Appendix A2",
        "the Gabor parameters are strongly correlated and heavy-tailed, so the code is length-scale invariant, "
        "self-similar and multiscale",
        "about cited work and the sampling scheme's design, not measured",
    ),
    (
        "Appendix A2",
        "two-dimensional Gabor functions are not orthogonal",
        "a mathematical fact (more vectors than dimensions), not a measurement",
    ),
    (
        "Appendix A3",
        "J_mu is the unique solution of the linear system for 0 < alpha <= 1, with det(A) = 1 - alpha p - "
        "alpha^3 (1 - p)",
        "a derivation; at alpha = 1 that determinant is 0, so the solution is unique only for alpha < 1, where "
        "the discounted claims check its ratio",
    ),
    (
        "Appendix A3",
        "the closed forms of J*_mu and J^G_mu component by component",
        "derivations; the discounted claims check the ratio of their first components and its limits",
    ),
)
"""(where in the paper, the statement, why no claim checks it), in the paper's order."""


def rows() -> list[dict[str, str]]:
    """The statements as rows of ``unchecked.csv``."""
    return [dict(zip(COLUMNS, entry)) for entry in UNCHECKED]

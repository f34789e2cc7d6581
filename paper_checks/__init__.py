"""The paper's qualitative claims, judged PASS / FAIL / INCONCLUSIVE on this package's runs.

`python -m paper_checks --scale SCALE` writes `results/<scale>/claims.csv` and `claims.md`;
`pytest paper_checks` (the user's check of the science, not CI) asserts that every claim
judgeable at a scale passes. The rule (docs/statistics.md): final performance of a seed is
the mean of its last 3 evaluations within the last quarter of its steps; arms are compared
with a one-sided Welch t-test at alpha = 0.05; a claim needs at least 2 complete seeds per
arm and a scale that trains the paper's problem, else it is INCONCLUSIVE with the reason.

Modules: `stats` (the rule, pure), `data` (run folders first, figure CSVs as fallback),
`claims` (the claims with their quoted sentences, and `judge`), `report` (CSV, markdown).
"""

from .claims import CLAIMS, Claim, Verdict, judge, judge_all, scale_problem
from .stats import RULE, Arm, Rule, final_window, seed_final, summarise, welch

__all__ = ["CLAIMS", "Claim", "Verdict", "judge", "judge_all", "scale_problem", "RULE", "Arm",
           "Rule", "final_window", "seed_final", "summarise", "welch"]

"""The paper's claims, judged SUPPORTED / CONTRADICTED / NOT SHOWN / NOT TESTABLE.

`python -m paper_checks --scale SCALE` writes `results/<scale>/claims.csv` and `claims.md`;
`pytest paper_checks --scale SCALE` (the user's check of the science, not CI; see
`paper_checks.conftest` for the installed form) fails on any CONTRADICTED claim. docs/statistics.md states the rule; in short, every claim asks
whether a confidence interval, no narrower than the evaluation resolves, lies inside the
claim's region (SUPPORTED), outside it (CONTRADICTED) or across its edge (NOT SHOWN); every
claim needs a SUPPORTED learning control; the directional claims of one run are decided
together (Benjamini-Hochberg); runs missing or a scale that cannot show the claim give NOT
TESTABLE.

Modules: `stats` (the rule, pure and vectorised: floors, tests, multiplicity), `data`
(run folders first, figure CSVs only without them), `claims` (the claims, their quoted
sentences, bounds, margins and controls, and `judge_all`), `cpu_analogues` (the CPU
scales' analogues, added to `claims.CLAIMS`), `tables` (CSV, markdown, the
docs' generated tables), `power` (the rule in synthetic worlds).
"""

from .claims import CLAIMS, Claim, Control, Verdict, judge, judge_all, scale_problem
from . import cpu_analogues  # noqa: F401,E402  (adds the CPU scales' analogue claims to CLAIMS)
from .stats import (CONTRADICTED, NOT_SHOWN, NOT_TESTABLE, OUTCOMES, RULE, SUPPORTED, Arm, Rule, bh,
                    decide, final_window, holm, one_sample, seed_final, summarise, welch)

__all__ = ["CLAIMS", "Claim", "Control", "Verdict", "judge", "judge_all", "scale_problem",
           "CONTRADICTED", "NOT_SHOWN", "NOT_TESTABLE", "OUTCOMES", "RULE", "SUPPORTED", "Arm",
           "Rule", "bh", "decide", "final_window", "holm", "one_sample", "seed_final", "summarise",
           "welch"]

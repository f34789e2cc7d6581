"""The user's check of the science: no claim judgeable at the scale may be CONTRADICTED.

SUPPORTED passes; CONTRADICTED fails (a finding about these runs: report it); NOT SHOWN
and NOT TESTABLE are skipped with their reason (too few seeds, too little budget, no
positive control; runs missing, or a scale such as smoke that cannot show the claim).
The verdict table is printed at the end of the session. Run with
`pytest paper_checks --scale gpu --results-dir results` from a checkout, or
`PAPER_CHECKS_SCALE=gpu PAPER_CHECKS_RESULTS=results pytest --pyargs paper_checks`.
"""

import pytest

from paper_checks.claims import CLAIMS
from paper_checks.stats import CONTRADICTED, SUPPORTED


@pytest.mark.parametrize("claim_id", [c.id for c in CLAIMS])
def test_claim(verdicts, claim_id):
    if claim_id not in verdicts:
        pytest.skip("not a claim of this scale (another scale's analogue)")
    v = verdicts[claim_id]
    if v.verdict not in (SUPPORTED, CONTRADICTED):
        pytest.skip(f"{v.verdict}: {v.reason}")
    assert v.verdict == SUPPORTED, f"{v.claim.summary}: {v.compared}: {v.reason}"

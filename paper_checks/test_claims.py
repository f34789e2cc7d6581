"""The user's check of the science: every claim judgeable at the scale must PASS.

A FAIL is a finding about these runs (report it in the README and the report); an
INCONCLUSIVE claim (missing runs, too few seeds, a scale such as smoke that cannot show
it) is skipped with its reason. The verdict table is printed at the end of the session.
Run with `pytest paper_checks [--scale gpu] [--results-dir results]`.
"""

import pytest

from paper_checks.claims import CLAIMS


@pytest.mark.parametrize("claim_id", [c.id for c in CLAIMS])
def test_claim(verdicts, claim_id):
    v = verdicts[claim_id]
    if v.verdict == "INCONCLUSIVE":
        pytest.skip(f"INCONCLUSIVE: {v.reason}")
    assert v.verdict == "PASS", f"{v.claim.summary}: {v.compared}: {v.reason}"

"""The pre-registration ledger (paper_checks.preregistration): generated from the claims,
and git history read right in both orders (definition before runs, runs before definition)."""

import subprocess

import pytest

from paper_checks import preregistration as prereg
from paper_checks.claims import CLAIMS

BY_ID = {c.id: c for c in CLAIMS}


def test_the_committed_ledger_is_generated_from_the_claims():
    assert prereg.main(["--check"]) == 0, "python -m paper_checks.preregistration --write"


def test_a_ledger_row_changes_when_a_claims_margin_or_arm_changes():
    import dataclasses
    claim = BY_ID["cpu3_fig6_r48_not_gt_r12"]
    assert prereg.row(dataclasses.replace(claim, margin=0.2))["limit"] != prereg.row(claim)["limit"]
    assert prereg.row(dataclasses.replace(claim, a="crl_3c_pd5_r6"))["a"] == "crl_3c_pd5_r6"


def _repo(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)
    git("init", "-q")
    git("config", "user.email", "t@t")
    git("config", "user.name", "t")
    return git


def _commit(git, root, path, text, message):
    f = root / path
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text)
    git("add", path)
    git("commit", "-qm", message)


LEDGER_STEP = "paper_checks/preregistered.csv"
R2, R6 = ("results/cpu3/runs/crl_3c_pd5_r2/seed0/run.json", "results/cpu3/runs/crl_3c_pd5_r6/seed0/run.json")


@pytest.mark.parametrize("order, state", [
    ((LEDGER_STEP, R2, R6), "pre-registered"),
    ((R6, LEDGER_STEP, R2), "pre-registered against committed arms"),
    ((R2, R6, LEDGER_STEP), "defined after its runs"),
])
def test_registration_reads_which_came_first(tmp_path, order, state):
    claim = BY_ID["cpu3_fig6_r6_gt_r2"]
    git = _repo(tmp_path)
    for path in order:
        text = prereg.ledger_text([claim]) if path == LEDGER_STEP else "{}"
        _commit(git, tmp_path, path, text, path)
    got = prereg.registration(claim, "cpu3", root=tmp_path)
    assert got.state == state, got
    assert got.registered and got.first_run
    assert got.known == (("crl_3c_pd5_r6",) if state.endswith("arms") else
                         () if state == "pre-registered" else ("crl_3c_pd5_r6", "crl_3c_pd5_r2"))


def test_a_claim_without_committed_runs_and_outside_git(tmp_path):
    claim = BY_ID["cpu3_fig6_r6_gt_r2"]
    assert prereg.registration(claim, "cpu3", root=tmp_path).state == "no git history"
    git = _repo(tmp_path)
    _commit(git, tmp_path, "paper_checks/preregistered.csv", prereg.ledger_text([claim]), "claims")
    assert prereg.registration(claim, "cpu3", root=tmp_path).state == "no runs committed"


# -- seeds needed to decide an ordering (paper_checks.stats.seeds_to_detect) --------------


def test_seeds_to_detect_gives_the_stated_power_by_simulation():
    """Monte Carlo of the rule itself (two normal arms, one-sided Welch at alpha 0.05): at the
    returned n the test rejects about 80% of the time, at n - 2 clearly less."""
    import numpy as np
    from scipy import stats as st

    from paper_checks.stats import RULE, seeds_to_detect

    gap, sd_a, sd_b = 0.15, 0.11, 0.08
    n = seeds_to_detect(gap, sd_a, sd_b, RULE)
    assert n is not None and 3 <= n <= 30

    def power(k, draws=20000):
        rng = np.random.default_rng(0)
        a = gap + sd_a * rng.standard_normal((draws, k))
        b = sd_b * rng.standard_normal((draws, k))
        return float(np.mean(st.ttest_ind(a, b, axis=1, equal_var=False, alternative="greater").pvalue < 0.05))

    assert 0.77 <= power(n) <= 0.90
    assert power(n - 2) < 0.77
    assert seeds_to_detect(-0.1, sd_a, sd_b, RULE) is None
    assert seeds_to_detect(1e-6, sd_a, sd_b, RULE) is None  # beyond 1000 seeds

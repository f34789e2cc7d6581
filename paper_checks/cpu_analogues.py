"""Analogues of the paper's claims on a CPU: at 2 cubes (the cpu scale's cpu_trends figure)
and on the paper's own 3-cube PD-5 task at a CPU budget (the cpu3 scale's cpu3_fig1 and
cpu3_fig7).

The cpu scale trains 2 x 256 towers on native MuJoCo for 122,880 decisions per run (issue
25), so the paper's own claims, stated for 3-5 cubes, 4 x 1024 towers and 2e8 steps, are
NOT TESTABLE there (`claims.scale_problem`). What a CPU can test is whether the paper's
trends hold at the smallest task that separates the arms within its budget: the same
sentences, the same kinds, metrics, bounds and learning controls, on the 2-cube arms of
Figures 3, 6 and 1 (`repro.registry.experiments.FIGURES["cpu_trends"]`). Each claim names the cpu
scale (`Claim.scales`), so it is judged there and only there; its id starts with `cpu_`
and its summary with "analogue, 2 cubes": a verdict here is about the trend at 2 cubes on
a CPU budget, never about the paper's numbers.

Left out: Figure 6's r = 6 and r = 48 (not trained at the cpu scale), Figure 1's long
horizon (raw StableCRL) and Figure 4's critic diagnostics (logged, not claimed here).

The cpu3 scale trains Figure 1's own 3-cube PD-5 arms, but with 2 x 256 towers and 1.3% of
the paper's steps, so `claims.scale_problem` keeps the paper's own claims NOT TESTABLE
there too; `cpu3_claims` states Figure 1's 3-cube PD-5 claims for that scale, each summary
naming the budget fraction and the network size, with easy-success versions of the two
comparisons (strict success, 0.02 m, may stay at its floor within the budget), and
`cpu3_fig7_claims` Figure 7's four ablation claims on easy success, as the paper states them.
"""

from __future__ import annotations

from repro.registry.experiments import budget_label
from repro.registry.figures import FIG4_DISTANCE_RATIO

from . import claims as c

SCALE = "cpu"
CUBES = 2
FIGURE = "cpu_trends"
PREFIX = "analogue, 2 cubes"


def _adder(out: list, figure: str, scale: str, **fixed):
    """add(**fields): one `claims.Claim` of `figure` judged at `scale` only, appended to `out`,
    with `fixed` as defaults; its control, unless given, is that one of its arms learned at
    all (`claims._rose`)."""
    def add(**kw):
        kw = {**fixed, **kw}
        kw.setdefault("control", c._rose(*(e for e in (kw.get("a"), kw.get("b")) if e)))
        out.append(c.Claim(figure=figure, scales=(scale,), **kw))
    return add


def analogue_claims() -> list:
    """The cpu scale's analogue claims, built from `claims.Claim` and its statements."""
    n, out = CUBES, []
    add = _adder(out, FIGURE, SCALE)

    # Figure 3: horizon reduction (raw -> PD-1 reward, PD-1 -> PD-5 easy success).
    for agent, name in (("ppo", "PPO"), ("crl", "CRL")):
        add(id=f"cpu_fig3_{agent}_pd1_reward_gt_raw", statement=c._S3_PD1, kind="greater",
            summary=f"{PREFIX}: {name} PD-1 reward > raw", metric="reward",
            a=f"{agent}_{n}c_pd1", b=f"{agent}_{n}c_raw")
        add(id=f"cpu_fig3_{agent}_pd5_easy_gt_pd1", statement=c._S3_PD5, kind="greater",
            summary=f"{PREFIX}: {name} PD-5 easy success > PD-1", metric="easy_success",
            a=f"{agent}_{n}c_pd5", b=f"{agent}_{n}c_pd1")

    # Figure 6: repetition factor r (entropy 0.1), easy success.
    r12 = c.Control(f"crl_{n}c_pd5_r12", "easy_success", 0.2,
                    "an arm of the same sweep must exceed 20%, else 'under 20%' holds for a "
                    "broken agent")
    for exp, r in ((f"crl_{n}c_pd5", 1), (f"crl_{n}c_pd5_r2", 2)):
        add(id=f"cpu_fig6_r{r}_under_20pct", statement=c._S6_LOW, kind="below",
            summary=f"{PREFIX}: r = {r} final easy success < 0.2", metric="easy_success", a=exp,
            bound=0.2, why=c._WHY_UNDER, control=r12)
    for lo, exp in ((1, f"crl_{n}c_pd5"), (2, f"crl_{n}c_pd5_r2")):
        add(id=f"cpu_fig6_r12_gt_r{lo}", statement=c._S6_UP, kind="greater",
            summary=f"{PREFIX}: r = 12 > r = {lo}", metric="easy_success",
            a=f"crl_{n}c_pd5_r12", b=exp)

    # Figure 1: StableCRL against CRL and PPO, short horizon (PD-5): success, the paper's
    # metric, and easy success, since within the cpu budget success at 2 cubes stays near
    # its floor for every agent (the 0.02 m threshold) while easy success separates them.
    for metric, tag, what in (("success", "", "success"), ("easy_success", "_easy", "easy success")):
        add(id=f"cpu_fig1_stablecrl_gt_crl_{n}c_pd5{tag}", statement=c._S1_CRL, kind="greater",
            summary=f"{PREFIX}: StableCRL > CRL, PD-5, {what}", metric=metric,
            a=f"stablecrl_{n}c_pd5", b=f"crl_{n}c_pd5")
        add(id=f"cpu_fig1_stablecrl_gt_ppo_{n}c_pd5{tag}", statement=c._S1_PPO, kind="greater",
            summary=f"{PREFIX}: StableCRL > PPO, PD-5, {what}", metric=metric,
            a=f"stablecrl_{n}c_pd5", b=f"ppo_{n}c_pd5")
    return out



CPU3 = "cpu3"
CPU3_FIGURE = "cpu3_fig1"


def cpu3_label() -> str:
    """'3 cubes PD-5, 2 x 256 towers, 1.3% of the paper's steps': what a cpu3 verdict is about."""
    return f"3 cubes PD-5, {budget_label(CPU3)}"


def cpu3_claims() -> list:
    """Figure 1's 3-cube PD-5 claims at the cpu3 scale (budget and towers in each summary)."""
    label, out = cpu3_label(), []
    a, crl, ppo = "stablecrl_3c_pd5", "crl_3c_pd5", "ppo_3c_pd5"
    add = _adder(out, CPU3_FIGURE, CPU3)

    for metric, tag, what in (("success", "", "success"), ("easy_success", "_easy", "easy success")):
        add(id=f"cpu3_fig1_stablecrl_gt_crl{tag}", statement=c._S1_CRL, kind="greater",
            summary=f"{label}: StableCRL > CRL, {what}", metric=metric, a=a, b=crl)
        add(id=f"cpu3_fig1_stablecrl_gt_ppo{tag}", statement=c._S1_PPO, kind="greater",
            summary=f"{label}: StableCRL > PPO, {what}", metric=metric, a=a, b=ppo)
    add(id="cpu3_fig1_crl_none", statement=c._S1_HARD, kind="below",
        summary=f"{label}: CRL success < 0.02", a=crl, bound=c.NO_PROGRESS, why=c._WHY_NONE,
        control=c.Control(a, "easy_success", c.NO_PROGRESS,
                          "the same CRL code on the same task and budget must reach easy "
                          "success, else a broken CRL passes"))
    return out


CPU3_FIGURE7 = "cpu3_fig7"


def cpu3_fig7_claims() -> list:
    """Figure 7's ablation claims at the cpu3 scale: the paper's four, on 3 cubes PD-5."""
    label, out = cpu3_label(), []
    crl, r12, ent, both = "crl_3c_pd5", "crl_3c_pd5_r12", "crl_3c_pd5_ent001", "stablecrl_3c_pd5"
    add = _adder(out, CPU3_FIGURE7, CPU3, metric="easy_success")

    add(id="cpu3_fig7_r12_gt_entropy", statement=c._S7_ALONE, kind="greater",
        summary=f"{label}: r = 12 alone > entropy 0.01 alone", a=r12, b=ent)
    add(id="cpu3_fig7_both_gt_r12", statement=c._S7_ALONE, kind="greater",
        summary=f"{label}: both > r = 12 alone", a=both, b=r12)
    add(id="cpu3_fig7_both_gt_entropy", statement=c._S7_BOTH, kind="greater",
        summary=f"{label}: both > entropy 0.01 alone", a=both, b=ent)
    add(id="cpu3_fig7_entropy_not_gt_crl", statement=c._S7_BOTH, kind="not_greater",
        summary=f"{label}: entropy 0.01 alone not > CRL", a=ent, b=crl, margin=0.1,
        why=c._WHY_RATE, control=c._learns(ent, "easy_success"))
    return out


CPU3_FIGURE6, CPU3_FIGURE3, CPU3_FIGURE4 = "cpu3_fig6", "cpu3_fig3", "cpu3_fig4"


def cpu3_fig6_claims() -> list:
    """Figure 6's sweep claims at the cpu3 scale, on easy success as the paper plots it: r = 1
    and r = 2 under 20%, r = 6 > r = 2, r = 12 > r = 2 and > r = 6, r = 48 not > r = 12."""
    label, out = cpu3_label(), []
    arm = {1: "crl_3c_pd5", 2: "crl_3c_pd5_r2", 6: "crl_3c_pd5_r6", 12: "crl_3c_pd5_r12",
           48: "crl_3c_pd5_r48"}
    add = _adder(out, CPU3_FIGURE6, CPU3, metric="easy_success")

    r12 = c.Control(arm[12], "easy_success", 0.2,
                    "an arm of the same sweep must exceed 20%, else 'under 20%' holds for a "
                    "broken agent")
    for r in (1, 2):
        add(id=f"cpu3_fig6_r{r}_under_20pct", statement=c._S6_LOW, kind="below",
            summary=f"{label}: r = {r} final easy success < 0.2", a=arm[r], bound=0.2,
            why=c._WHY_UNDER, control=r12)
    for hi, lo in ((6, 2), (12, 2), (12, 6)):
        add(id=f"cpu3_fig6_r{hi}_gt_r{lo}", statement=c._S6_UP, kind="greater",
            summary=f"{label}: r = {hi} > r = {lo}", a=arm[hi], b=arm[lo])
    add(id="cpu3_fig6_r48_not_gt_r12", statement=c._S6_SAT, kind="not_greater",
        summary=f"{label}: r = 48 not > r = 12 (batch 256: about 5 trajectories a batch)",
        a=arm[48], b=arm[12], margin=0.1, why=c._WHY_RATE,
        control=c._learns(arm[48], "easy_success"))
    return out


def cpu3_fig3_claims() -> list:
    """Figure 3's CRL claims at 3 cubes (raw, PD-1, PD-5), and the design card's own claim,
    "PD-5 beats raw actions", for CRL in both easy success and reward."""
    out = []
    label = f"3 cubes, {budget_label(CPU3)}"
    raw, pd1, pd5 = "crl_3c_raw", "crl_3c_pd1", "crl_3c_pd5"
    add = _adder(out, CPU3_FIGURE3, CPU3)

    add(id="cpu3_fig3_crl_pd1_reward_gt_raw", statement=c._S3_PD1, kind="greater",
        summary=f"{label}: CRL PD-1 reward > raw", metric="reward", a=pd1, b=raw)
    add(id="cpu3_fig3_crl_pd5_easy_gt_pd1", statement=c._S3_PD5, kind="greater",
        summary=f"{label}: CRL PD-5 easy success > PD-1", metric="easy_success", a=pd5, b=pd1)
    for metric, what in (("easy_success", "easy success"), ("reward", "reward")):
        add(id=f"cpu3_fig3_crl_pd5_{metric}_gt_raw", statement=_S3_CAPTION, kind="greater",
            summary=f"{label}: CRL PD-5 beats raw actions, {what}", metric=metric, a=pd5, b=raw)
    return out


_S3_CAPTION = "Reducing the effective horizon increases performance for both PPO and CRL."
"""Figure 3's caption: the design card's "PD-5 beats raw actions" in the paper's words."""


def cpu3_fig4_claims() -> list:
    """Figure 4's critic claims at 3 cubes: the orderings raw > PD-1 > PD-5 of the distance
    ratio (the raw-space one the figure draws, `FIG4_DISTANCE_RATIO`) and of the shortcut
    accuracy, critic accuracy below raw's for PD-1 and PD-5, and the paper's magnitudes
    (~150, ~9, ~2; shortcut accuracy with raw actions nearly 100%)."""
    out = []
    label = f"3 cubes, {budget_label(CPU3)}"
    arms = {"raw": "crl_3c_raw", "pd1": "crl_3c_pd1", "pd5": "crl_3c_pd5"}
    crl = c.Control(arms["raw"], "reward", None,
                    "the critic's diagnostics are those of a learning CRL: the reward of one of "
                    "the figure's CRL runs rose above its untrained first evaluation",
                    others=(arms["pd1"], arms["pd5"]))
    add = _adder(out, CPU3_FIGURE4, CPU3, control=crl)
    ratio = FIG4_DISTANCE_RATIO

    for metric, statement, what in ((ratio, c._S4_RATIO, "distance ratio (raw space)"),
                                    ("shortcut_accuracy", c._S4_SHORTCUT, "shortcut accuracy")):
        add(id=f"cpu3_fig4_{metric}_pd1_lt_raw", statement=statement, kind="less",
            summary=f"{label}: CRL {what} PD-1 < raw", metric=metric, a=arms["pd1"], b=arms["raw"])
        add(id=f"cpu3_fig4_{metric}_pd5_lt_pd1", statement=statement, kind="less",
            summary=f"{label}: CRL {what} PD-5 < PD-1", metric=metric, a=arms["pd5"], b=arms["pd1"])
    for tag, name in (("pd1", "PD-1"), ("pd5", "PD-5")):
        add(id=f"cpu3_fig4_critic_accuracy_{tag}_lt_raw", statement=c._S4_CRITIC, kind="less",
            summary=f"{label}: CRL critic accuracy {name} < raw", metric="critic_accuracy",
            a=arms[tag], b=arms["raw"])
    for tag, target in zip(("raw", "pd1", "pd5"), c.DISTANCE_RATIO_TARGETS):
        add(id=f"cpu3_fig4_distance_ratio_{tag}_about_{target:g}", statement=c._S4_RATIO,
            kind="magnitude", summary=f"{label}: CRL distance ratio (raw space) {tag} ~ {target:g}",
            metric=ratio, a=arms[tag], target=target, window=c.DISTANCE_RATIO_WINDOWS[target],
            why=c._WHY_MAG)
    add(id="cpu3_fig4_shortcut_raw_nearly_1", statement=c._S4_NEARLY, kind="above",
        summary=f"{label}: CRL shortcut accuracy raw > 0.9", metric="shortcut_accuracy",
        a=arms["raw"], bound=0.9, why=c._WHY_NEARLY)
    return out


c.register(analogue_claims() + cpu3_claims() + cpu3_fig7_claims() + cpu3_fig6_claims()
           + cpu3_fig3_claims() + cpu3_fig4_claims())

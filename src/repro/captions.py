"""What the HTML report (`snakemake --report report.html`) says beside each figure.

`CAPTIONS` holds, per figure, the claim of the paper that the figure tests (paper.md's
caption, in short) and how to read it; the report's caption template (report/figure.rst)
shows it. `section` puts the figures this package adds under "Beyond the paper".
"""

from __future__ import annotations

from repro.experiments import ALL_FIGURES

CAPTIONS: dict[str, str] = {
    "fig1": "Claim (paper Figure 1): StableCRL solves long-horizon block stacking without "
            "explicit horizon reduction, and is much stronger than CRL. Success rate of PPO "
            "(dashed), CRL and StableCRL on 3, 4 and 5 cubes, short horizon (PD-5, top) and "
            "long horizon (raw actions, bottom).",
    "fig2": "Claim (paper Figure 2): the MJX environment trains far faster than the "
            "host-stepped BuilderBench architecture (about 16x for PPO on 3 cubes, 8.7x for "
            "CRL on 8 cubes in the paper). Training steps per second against the number of "
            "cubes, for PPO and CRL on both backends; left, rendered scenes when present.",
    "fig3": "Claim (paper Figure 3): BuilderBench is a horizon problem. Easy success rate "
            "(top) and reward (bottom) of PPO and CRL on 4 cubes with raw actions, PD-1 and "
            "PD-5: re-parameterising actions (PD-1) raises reward, and reducing the horizon "
            "(PD-5) raises success, for both agents.",
    "fig4": "Claim (paper Figure 4): horizon reduction implicitly regularises the CRL critic. "
            "With raw actions the contrastive problem is trivial (distance ratio near 150, "
            "shortcut accuracy near 100%); PD-1 and PD-5 lower the distance ratio (to about 9 "
            "and 2), the shortcut accuracy and the critic accuracy. The distance ratio drawn "
            "is mean negative over mean positive ||s - g|| in raw goal space (cube positions "
            "of the anchor against the sampled goals), the one whose magnitudes match those "
            "numbers; the representation-space ratio (the authors' logits_neg / logits_pos) "
            "is logged beside it as distance_ratio.",
    "fig5": "Claim (paper Figure 5): naive scaling of CRL fails. Reward and easy success of "
            "CRL on 4 cubes, PD-5, with the default 4 x 1024 MLP (9.8M parameters over actor "
            "and critic), a residual network of 16 blocks x 256 (the authors' crl-block-pd.py "
            "default, 12.8M parameters: what the paper calls an equal parameter count) and "
            "one of 32 layers (8 blocks) x 1024 (101M): neither larger network does better.",
    "fig6": "Claim (paper Figure 6): in-trajectory negatives help, and gains saturate at a "
            "repetition factor of 12. Easy success rate on 4 cubes, PD-5, for r in "
            "{1, 2, 6, 12, 48}, PPO dashed: r = 1, 2 stay under 20%, r = 6 improves much, "
            "r = 12 more, r = 48 adds little.",
    "fig7": "Claim (paper Figure 7): of StableCRL's two changes, the repetition factor "
            "(r = 12) matters most alone, entropy 0.01 alone is not particularly effective, "
            "and both together are best. Success and easy success on 4 cubes, PD-5.",
    "fig8": "Claim (paper Figure 8): scaling StableCRL to 32 x 1024 residual towers "
            "(StableCRL-Scaled) helps on the hardest tasks: it alone makes progress on "
            "5 cubes with raw actions and beats StableCRL on 6 cubes PD-5, at the cost of "
            "variance (lower means on some easier tasks). Success rate per task.",
    "ext_reset": "Beyond the paper (no anchor has this figure): the paper explains CRL's "
                 "failure on long horizons by an 'implicit context' shared by consecutive "
                 "states, which in-trajectory negatives remove. The authors' training "
                 "environments restart a finished episode from its own first state (same "
                 "cubes, same goal), so an environment's episodes share context until the "
                 "periodic hard reset; here CRL and StableCRL on 4 cubes, PD-5, train with that "
                 "first-state auto-reset (solid, the runs of Figures 6-7) and with a fresh "
                 "start and goal at every auto-reset (dashed). Success, easy success, shortcut "
                 "accuracy and the raw-space distance ratio.",
    "cpu_controls": "Beyond the paper: positive controls of the cpu scale (not a figure of "
                    "the paper): PPO (dashed, trained on the dense reward), CRL and StableCRL (goals only) on "
                    "one cube with PD-5, native MuJoCo and 2 x 256 towers on a 2-core CPU. "
                    "Each agent must end far above its untrained first evaluation; if one does "
                    "not, the pipeline is broken, and no analogue claim that needs it as a "
                    "control is judged.",
    "cpu_trends": "Beyond the paper: the trends of Figures 6, 1 and 3 at 2 cubes (PD-5 unless "
                  "said), the smallest task that separates the arms within a CPU budget of "
                  "about an hour for the whole scale (the paper's smallest is 3 cubes). Top: "
                  "easy success and success of CRL with repetition factor r = 1, 2, 12 "
                  "(entropy 0.1; PPO dashed), and of PPO, CRL and StableCRL (r = 12, entropy "
                  "0.01). Bottom: easy success and reward of PPO and CRL with raw actions, "
                  "PD-1 and PD-5. Analogues of the paper's claims, judged as such "
                  "(paper_checks/cpu_analogues.py); they test the trends at 2 cubes, not the "
                  "paper's numbers.",
}


BEYOND_THE_PAPER = ("ext_reset", "cpu_controls", "cpu_trends")
"""Figures this package adds; the report shows them in their own section."""


def section(figure: str) -> str:
    """The report section of a figure: "Figures" (the paper's) or "Beyond the paper"."""
    return "Beyond the paper" if figure in BEYOND_THE_PAPER else "Figures"


def caption(figure: str) -> str:
    """The claim a figure tests, for the report."""
    if figure not in CAPTIONS:
        raise ValueError(f"unknown figure {figure!r}; allowed: {', '.join(ALL_FIGURES)}")
    return CAPTIONS[figure]

"""config/schema.yaml's registry-derived part, generated: the allowed scales and figures
and the seed bound come from the code (`repro.registry.experiments.SCALES`, `repro.registry.figures.SPECS`,
`repro.pipeline.run_plan.MAX_SEEDS`), so the schema the Snakefile validates a config against can
never list a figure or scale the package lacks, or miss one it has.

    python -m repro.docgen.config_schema                               # print the block
    python -m repro.docgen.config_schema --check config/schema.yaml    # exit 1 when it differs
    python -m repro.docgen.config_schema --write config/schema.yaml    # rewrite it

The block lies between the `# registry:begin` and `# registry:end` lines of the schema's
`properties`; the rest of the file (the keys, their types, what they mean) is written by
hand.
"""

from __future__ import annotations

from repro.registry import experiments
from repro import generated
from repro.pipeline import run_plan

BLOCK = generated.Block("registry", comment="# {}")
SCHEMA = "config/schema.yaml"


def _enum(values) -> str:
    return "[" + ", ".join(values) + "]"


def block(root: str | None = None) -> str:
    """The schema's properties `scale`, `seeds` and `figures`, from the registry."""
    return "\n".join([
        "  scale:",
        "    description: Budget of every training run (repro.registry.experiments.SCALES).",
        "    type: string",
        f"    enum: {_enum(experiments.SCALES)}",
        "  seeds:",
        "    description: Seeds per experiment; null means the scale's own count.",
        '    type: ["integer", "null"]',
        "    minimum: 1",
        f"    maximum: {run_plan.MAX_SEEDS}  # repro.pipeline.run_plan.MAX_SEEDS",
        "  figures:",
        "    description: Figures built by the default target; null means the scale's own.",
        '    type: ["array", "null"]',
        "    items:",
        "      type: string",
        f"      enum: {_enum(experiments.ALL_FIGURES)}  # repro.registry.figures.SPECS",
        "    uniqueItems: true",
    ])


def main(argv=None) -> int:
    return generated.main(BLOCK, block, "python -m repro.docgen.config_schema", __doc__.split("\n")[0],
                          None, argv)


if __name__ == "__main__":
    raise SystemExit(main())

"""Parameter counts of the DreamerV3 agent per size recipe (debug, small, cpu, paper).

    python benchmarks/agent_params.py --out benchmarks/results

Counts use the forager's spaces (64x64x3 "rgb", an 8-item "inventory", Discrete(12)); see
`cpp_mujoco.agent.parameter_counts`. Prints the table; `--out DIR` writes DIR/agent_params.json and
DIR/agent_params.md (the committed ones: benchmarks/results).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cpp_mujoco.agent import parameter_counts
from cpp_mujoco.training.config import SIZE_RECIPES, agent_config


def widths(name: str) -> str:
    c = agent_config(name)
    wm = c.world_model
    return (f"cnn depth {wm.encoder_cnn.depth}, deter {wm.rssm.deter}, hidden {wm.rssm.hidden}, "
            f"stoch {wm.rssm.stoch}x{wm.rssm.classes}, mlp {wm.encoder_mlp.layers}x{wm.encoder_mlp.units}, "
            f"batch {c.batch_size}x{c.batch_length}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help="write OUT/agent_params.json and OUT/agent_params.md (the committed ones: "
                             "benchmarks/results); default: print the table, write nothing")
    args = parser.parse_args(argv)
    counts = {name: parameter_counts(agent_config(name)) for name in SIZE_RECIPES}
    rows = list(counts[SIZE_RECIPES[0]])
    lines = ["# Agent parameter counts", "",
             "Command: `python benchmarks/agent_params.py" + (f" --out {args.out}`" if args.out else "`"), "",
             "Spaces: rgb 64x64x3 + inventory (8,), Discrete(12). Trainable parameters; the slow critic",
             "(an EMA copy of the critic) is not counted.", ""]
    lines += [f"- `{name}`: {widths(name)}" for name in SIZE_RECIPES] + [""]
    lines += ["| component | " + " | ".join(SIZE_RECIPES) + " |", "|---|" + "---:|" * len(SIZE_RECIPES)]
    lines += [f"| {row} | " + " | ".join(f"{counts[p][row]:,}" for p in SIZE_RECIPES) + " |" for row in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "agent_params.md").write_text(text)
    (args.out / "agent_params.json").write_text(json.dumps(counts, indent=2) + "\n")


if __name__ == "__main__":
    main()

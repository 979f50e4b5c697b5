"""Plot learning curves written by benchmarks.experiments.maskppo_curve (J vs simulator moves) with reference lines.

    python -m benchmarks.experiments.plot_curves benchmarks/results/maskppo_curve_paper.json \\
        --out benchmarks/results/maskppo_curve_paper.png
"""

from __future__ import annotations

import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("curves", nargs="+", help="JSON files of benchmarks.experiments.maskppo_curve")
    ap.add_argument("--out", required=True)
    ap.add_argument("--ref", action="append", default=[], help="NAME=J: a horizontal reference line")
    args = ap.parse_args()
    fig, ax = plt.subplots(figsize=(7, 4))
    for path in args.curves:
        data = json.load(open(path))
        rows = data["rows"]
        label = data.get("label") or path.rsplit("/", 1)[-1].removesuffix(".json")
        ax.plot([r["moves"] for r in rows], [r["J_test"] for r in rows], marker="o", label=label)
    for ref in args.ref:
        name, value = ref.split("=")
        ax.axhline(float(value), ls="--", lw=1, color="grey")
        ax.text(0, float(value), f" {name}", va="bottom", fontsize=8, color="grey")
    ax.set_xlabel("simulator moves (training budget currency)")
    ax.set_ylabel("J on test tasks 0-4 (argmax policy), lower is better")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()

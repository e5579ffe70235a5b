"""Table of a fidelity screen (`fidelity_screen.sh`): final success per probe, learning-rate
variant and condition, mean over the tuning seeds (last 100 episodes), with the paper's figure.

    python experiments/calibration/fidelity_table.py OUT_DIR
"""

import json
import pathlib
import sys

from airhockey_jax.catalogue import paper_targets

PAPER = {name: f"{100 * level:.0f} %" + (f" by {ep}" if ep else "") for name, (level, ep, _) in paper_targets().items()}


def main(out: str) -> None:
    rows = []
    for path in sorted(pathlib.Path(out).glob("*/summary.json")):
        s = json.loads(path.read_text())
        by_variant = {}
        for name, c in s["conditions"].items():
            cond, _, variant = name.partition("@")
            by_variant.setdefault(variant, {})[cond] = (c["final_success_mean"], c["episodes_to_90pct"])
        for variant, conds in by_variant.items():
            rows.append((path.parent.name, variant, conds))
    present = {c for _, _, conds in rows for c in conds}
    cols = [c for c in PAPER if c in present]
    print("| probe | variant | " + " | ".join(cols) + " | mean |")
    print("|---" * (len(cols) + 3) + "|")
    print("| paper | | " + " | ".join(PAPER[c] for c in cols) + " | |")
    for probe, variant, conds in rows:
        vals = [conds.get(c, (float("nan"), None))[0] for c in cols]
        cells = [f"{100 * v:.1f}" for v in vals]
        print(f"| {probe} | {variant} | " + " | ".join(cells) + f" | {100 * sum(vals) / len(vals):.1f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "outputs/fidelity_screen")

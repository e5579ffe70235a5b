"""The set-up screen's table (experiments/setup/README.md): per program and rule, each
condition's final success over the last 100 episodes, mean over seeds, with the episode by which
the mean reaches 90 % where it does; and the seeds below 50 %.

    python experiments/setup/table.py SCREEN_DIR [PROGRAM ...]
"""

import json
import os
import sys


def main(folder: str, programs) -> None:
    for prog in programs:
        conds = json.load(open(os.path.join(folder, f"{prog}_summary.json")))["conditions"]
        rules = sorted({k.split("@")[1] for k in conds}, key=lambda r: [k.split("@")[1] for k in conds].index(r))
        names = list(dict.fromkeys(k.split("@")[0] for k in conds))
        print(f"\n## {prog}\n| rule | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
        for r in rules:
            cells = []
            for n in names:
                c = conds[f"{n}@{r}"]
                cell = f"{100 * c['final_success_mean']:.1f}"
                if c["episodes_to_90pct"] is not None:
                    cell += f"@{c['episodes_to_90pct']}"
                low = [i for i, s in enumerate(c.get("final_success_per_seed", [])) if s < 0.5]
                cells.append(cell + (f" ({len(low)} low)" if low else ""))
            print(f"| {r} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    folder = sys.argv[1]
    progs = sys.argv[2:] or sorted(f[:-13] for f in os.listdir(folder) if f.endswith("_summary.json"))
    main(folder, progs)

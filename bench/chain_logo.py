"""Leave-one-group-out choice of ``ForwardModels(chain=...)`` from horizon tables.

Usage: python bench/chain_logo.py hold=RUN1.txt match=RUN2.txt ... (the first must be
named hold: today's behaviour, the reference). Each RUN is the printed output of
`bench/forward_models.py --horizons 0.1,0.25,0.5,1.0 --learned --suite 1` run with that
chain as the default.

Score of a group under an option: mean over 0.25 s and 0.5 s of p2v / constant velocity
(the denominator is deterministic, the same in every run; ridge and MLP vary by run).
For each held-out group, the option with the lowest mean score over the other groups is
chosen; its held-out score is compared with hold's (today's)."""

import sys

import numpy as np


def parse(path):
    lines = open(path).read().splitlines()
    i = max(k for k, line in enumerate(lines) if not line.strip())
    rows = {}
    for line in lines[i + 1:]:
        parts = line.split()
        if len(parts) < 10 or parts[0].startswith("-") or parts[0] in ("data", "suite,"):
            continue
        rows[(parts[0], float(parts[1]))] = (float(parts[4]), float(parts[-3]))  # p2v, p2v/cv
    return rows

opts = {p.split("=")[0]: parse(p.split("=")[1]) for p in sys.argv[1:]}
names = sorted({n for r in opts.values() for n, _ in r})
hs = (0.25, 0.5)
score = {o: {n: np.mean([r[(n, h)][1] for h in hs]) for n in names} for o, r in opts.items()}
print("| held-out group | " + " | ".join(opts)
      + " | chosen on the others | held-out score | vs hold |")
print("|" + "---|" * (len(opts) + 4))
tot = []
for g in names:
    others = {o: np.mean([score[o][n] for n in names if n != g]) for o in opts}
    c = min(others, key=others.get)
    tot.append(score[c][g] / score["hold"][g])
    print(f"| {g} | " + " | ".join(f"{score[o][g]:.3f}" for o in opts)
          + f" | {c} | {score[c][g]:.3f} | {score[c][g] / score['hold'][g]:.3f} |")
print("mean held-out score / hold's:", round(float(np.mean(tot)), 4))
print("\ncells (p2v error, rad) worse than hold at 0.25-0.5 s by more than 1%:")
for o in opts:
    if o == "hold":
        continue
    ref = opts["hold"]
    worse = [f"{n}@{h:g}: {ref[(n, h)][0]:.3f}->{opts[o][(n, h)][0]:.3f}"
             for n in names for h in hs if opts[o][(n, h)][0] > 1.01 * ref[(n, h)][0]]
    print(f"  {o}: {', '.join(worse) or 'none'}")

"""The last consulted decisions before each collision of a ``model_fidelity.py`` run:
what the model predicted for the plan it chose against what the truth gave that plan.

    python benchmarks/results/lookahead/s40/show_fidelity.py RUN.npz [DECISIONS_BACK]
"""
import sys

import numpy as np

from jaxnav.lookahead import NO_HIT, plans


def main():
    d = np.load(sys.argv[1])
    back = int(sys.argv[2]) if len(sys.argv) > 2 else 6
    first = plans(20)[:, 0]
    for e in np.flatnonzero(d["collided"]):
        rows = np.flatnonzero(d["episode"] == e)
        print(f"episode {e}: {len(rows)} consulted decisions, last {d['decision'][rows[-1]]}")
        for i in rows[-back:]:
            chosen = np.flatnonzero(first == d["action"][i])
            fmt = lambda hit, gap: "hit %.1f" % hit if hit < NO_HIT else "gap %.2f" % gap  # noqa: E731
            model = " ".join(fmt(d["m_hit"][i, p], d["m_gap"][i, p]) for p in chosen)
            truth = " ".join(fmt(d["t_hit"][i, p], d["t_gap"][i, p]) for p in chosen)
            clear = int(np.sum(d["t_hit"][i] >= NO_HIT))
            print(f"  decision {d['decision'][i]:4d} action {d['action'][i]}  model [{model}]  truth [{truth}]"
                  f"  truly clear plans {clear}/13")


if __name__ == "__main__":
    main()

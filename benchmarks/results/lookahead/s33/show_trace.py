import pickle, sys, numpy as np
d = pickle.load(open(sys.argv[1], "rb")); eps = [int(x) for x in sys.argv[2].split(",")]
back = int(sys.argv[3]) if len(sys.argv) > 3 else 12
steps = sorted(d["trace"]["steps"], key=lambda s: int(s[0]))
plans = {}
for tag, t, rows, cons, taken, repl, g, h in d["trace"]["plans"]:
    for i, r in enumerate(rows):
        if cons[i]:
            plans[(int(tag), int(t), int(r))] = (int(taken[i]), bool(repl[i]), g[i], h[i])
for e in eps:
    L = int(d["length"][e]); last = (L - 1) // 5
    print(f"== episode {e} length {L} last decision {last} collided {bool(d['collided'][e])}")
    for s in steps:
        t = int(s[0])
        if t < last - back or t > last: continue
        t_, prop, act, cons, over, forced, done, pose, mr, vel = s
        line = f"t={t:4d} prop={int(prop[e])} act={int(act[e])} cons={int(cons[e])} over={int(over[e])} forced={int(forced[e])} pose=({pose[e][0]:.1f},{pose[e][1]:.1f},{np.degrees(pose[e][2]):.0f}) u={vel[e][0]:.2f} r={vel[e][2]:.2f} minr={mr[e]:.2f}"
        for tag in (0, 1):
            if (tag, t, e) in plans:
                a, o, g, h = plans[(tag, t, e)]
                line += f"\n     tag{tag} gap=" + " ".join(f"{x:.1f}" for x in g) + " hit=" + " ".join("-" if x >= 1e8 else f"{x:.1f}" for x in h)
        print(line)

"""Per-decision trace of the checked evaluator (diagnostic; needs trace.patch applied in a
scratch worktree, run from the repository root with that worktree first on PYTHONPATH):

    git worktree add /tmp/trace HEAD && git -C /tmp/trace apply benchmarks/results/lookahead/s33/trace.patch
    PYTHONPATH=/tmp/trace python /tmp/trace/benchmarks/results/lookahead/s33/trace_run.py POLICY asv:head_on 100 OUT.pkl world=truth
    TRACE_PASSIVE=1 ...   # the check predicts at every decision but never acts: the agent alone, with the check's predictions

Then show_trace.py OUT.pkl EPISODES [BACK | --window FIRST LAST] and all_collide.py OUT.pkl.
"""
import os, sys, pickle, numpy as np
sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))
from check_anatomy import rollout
from jaxnav import suite as S, evaluator as E
from jaxnav.evaluator import CheckConfig
from jaxnav.policy_file import agent_period_steps, load_policy
policy, name, episodes, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
fields = dict(a.split("=", 1) for a in sys.argv[5:])
types = {k: bool if v is None else type(v) for k, v in CheckConfig()._asdict().items()}
read = lambda k, v: v.lower() in ("1", "true", "yes") if types[k] is bool else types[k](v)
check = CheckConfig(**{k: read(k, v) for k, v in fields.items()})
w, m = load_policy(policy); period = agent_period_steps(m)
cond = S.select("agv", [name])[0]
r = rollout(w, cond, episodes, period, check)
print("collided", np.flatnonzero(np.asarray(r.collided)).tolist())
pickle.dump({"trace": E.TRACE, "collided": np.asarray(r.collided), "length": np.asarray(r.length)}, open(out, "wb"))

"""The overlapped trainer's two segment programs (actors, learner) alone and side by side:
wall and process CPU time per segment, median of ROUNDS (default 12).

    python benchmarks/results/trainer/segment_cpu.py
    XLA_FLAGS=--xla_cpu_multi_thread_eigen=false python benchmarks/results/trainer/segment_cpu.py
    PROF=1 ROUNDS=2 python benchmarks/results/trainer/segment_cpu.py   # + a profile of the actors' segment
"""
import sys, time, os, threading
import numpy as np
import jax, jax.numpy as jnp, optax
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jaxnav.dqn as D
from jaxnav.train import build_parser, config_from_args
if os.environ.get("FLAT"):
    _o = D.make_optimizer; D.make_optimizer = lambda c: optax.flatten(_o(c))
trainer = D.Trainer(config_from_args(build_parser().parse_args([])))
state = trainer.init(jax.random.key(0))
for _ in range(3):
    state, _ = trainer.run_chunk(state)
A, L = ([part] for part in D.Trainer.split_state(state))
params, inflight = state.params, state.inflight
def actor():
    A[0], _, _ = jax.block_until_ready(trainer._actor_segment(params, A[0]))
def learner():
    L[0], _ = jax.block_until_ready(trainer._learner_segment(params, L[0], inflight))
actor(); learner()
res = {"actor": [], "learner": [], "both": []}; cpu = {"actor": [], "learner": [], "both": []}
for r in range(int(os.environ.get("ROUNDS", 12))):
    c = time.process_time(); t = time.perf_counter(); actor(); res["actor"].append(time.perf_counter() - t); cpu["actor"].append(time.process_time() - c)
    c = time.process_time(); t = time.perf_counter(); learner(); res["learner"].append(time.perf_counter() - t); cpu["learner"].append(time.process_time() - c)
    c = time.process_time(); t = time.perf_counter(); th = threading.Thread(target=learner); th.start(); actor(); th.join(); res["both"].append(time.perf_counter() - t); cpu["both"].append(time.process_time() - c)
seg_steps = trainer.overlap * trainer.config.num_envs * trainer.config.agent_period_steps
for k, v in res.items():
    print(f"{os.environ.get('FLAT','')} {k:8s} median {np.median(v)*1e3:.1f} ms  min {np.min(v)*1e3:.1f}  cpu {np.median(cpu[k])*1e3:.1f} ms" + (f"  -> {seg_steps/np.median(v):,.0f} control steps/s" if k == "both" else ""))
if os.environ.get("PROF"):
    from benchmarks._profile import traced
    import collections, glob, gzip, json, shutil
    shutil.rmtree("/tmp/jaxnav_actor_profile", ignore_errors=True)
    traced(lambda: trainer._actor_segment(params, A[0]), "/tmp/jaxnav_actor_profile", top=45)
    traces = sorted(glob.glob("/tmp/jaxnav_actor_profile/**/*.trace.json.gz", recursive=True))
    ev = [e for e in json.load(gzip.open(traces[-1]))["traceEvents"] if e.get("ph") == "X" and not e["name"].startswith(("ThunkExecutor", "$", "Pjit", "Slinky"))]
    print("ops", len(ev), "sum ms", sum(e["dur"] for e in ev)/1e3, "per iteration", len(ev)/trainer.overlap)
    kinds = collections.Counter(); kt = collections.Counter()
    import re
    for e in ev:
        k = re.sub(r"[.\d]+$", "", e["name"]); kinds[k] += 1; kt[k] += e["dur"]
    for k, n in kinds.most_common(25): print(f"   {k:40s} n={n:7d} {kt[k]/1e3:8.2f} ms")
    open("/tmp/jaxnav_actor.hlo", "w").write(trainer._actor_segment.lower(params, A[0]).compile().as_text())

"""Compile and first-run times of the default training run's programs (trainer init, the
first chunk, a validation, the built-in evaluation), each with its CPU time; the second
call of each is the program alone.

    JAXNAV_COMPILATION_CACHE=off [XLA_FLAGS=--xla_backend_optimization_level=N] \
        python benchmarks/results/trainer/compile_probe.py      # README, "Trainer speed"
"""
import time

import jax

from jaxnav import dqn, loop
from jaxnav.config import TrainConfig
from jaxnav.evaluator import evaluate_builtins, shared_evaluator
from jaxnav.presets import domain_of
from jaxnav.scenarios import builtin_names


def timed(label, fn):
    wall, cpu = time.perf_counter(), time.process_time()
    result = jax.block_until_ready(fn())
    print(f"{label}: wall {time.perf_counter() - wall:.2f} s cpu {time.process_time() - cpu:.2f} s", flush=True)
    return result


config = TrainConfig()
vehicle = config.vehicles[0]
trainer = timed("trainer", lambda: dqn.trainer_for(config))
state = timed("init", lambda: trainer.init(jax.random.PRNGKey(config.seed)))
state, _ = timed("chunk 1", lambda: trainer.run_chunk(state))
state, _ = timed("chunk 2", lambda: trainer.run_chunk(state))
validator = shared_evaluator(vehicle, config.validation_layouts, agent_period_steps=config.agent_period_steps)
weights = loop.policy_weights(state, 0)
for n in (1, 2):
    timed(f"validation {n}", lambda: validator.validate(weights, seed=1))
evaluator = shared_evaluator(vehicle, config.eval_episodes, agent_period_steps=config.agent_period_steps)
names = builtin_names(domain_of(vehicle))
for n in (1, 2):
    timed(f"built-in evaluation {n}", lambda: evaluate_builtins(weights, vehicle, names, config.eval_episodes,
                                                                seed=1000, evaluator=evaluator))

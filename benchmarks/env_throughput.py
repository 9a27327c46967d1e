"""Environment throughput in control steps per second (0.1 s of simulated time each).

    python benchmarks/env_throughput.py [--vehicles agv wamv] [--envs 1 256 1024 4096 16384]
        [--reset-fraction 0.0625] [--scan-history H] [--encounter-prob P] [--drifting-prob P]
        [--sensor-model] [--scan-memory K] [--profile DIR] [--json OUT]

Full stack per control step: 24-beam LiDAR against the padded world (16 circle + 40
segment slots = 56 primitives including the 4 walls; from 256 envs ``VecEnv``'s broad
phase narrows each decision's control steps and closing scan to the 4 + 16 primitives
near the vehicle, bit for bit the same), dynamics, ILOS + PID, Algorithm 1,
collision check, the sensor-noise hook (off by default, as in training); random actions; auto-reset. ``--reset-fraction F`` draws ceil(F N) fresh layouts
per decision (optimistic resets, ``VecEnv.batch_step``); 1 draws one per env. Compile time is measured
separately (the first call). Memory per env: the state's buffers, and the peak of the
compiled program (XLA's memory analysis: arguments + outputs + temporaries - aliased)
divided by the env count. ``--scan-history``, ``--encounter-prob`` and ``--drifting-prob``
set the observation's history and the moving obstacles as the training config's fields
of those names do (``dqn.with_moving_obstacles``). ``--sensor-model`` runs the boat's full
sensor model (``NavEnv(sensor_model=True)``, ``FULL_SENSORS``): the wave-pitched scan at
the preset's mount height in a random sea up to 4 / 2 degrees of pitch / roll, half the
circles 0.35 m buoys, water rejection from an IMU with 0.1 degree noise, LiDAR noise
0.03 m and 2 % dropout, GPS sigma 1.5 m and compass sigma 2 degrees. ``--scan-memory K``
sets the scan memory (default: the preset's, 2 for the vessels, 0 for the ground robot).
``--profile DIR`` writes a ``jax.profiler`` trace of one timed run per row (open with
Perfetto) and prints and records its slowest XLA ops.
"""

import argparse
import json
import math
import os
import platform
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

FULL_SENSORS = dict(gps_noise_std=1.5, compass_noise_std=math.radians(2.0), imu_noise_std=math.radians(0.1),
                    max_pitch_amplitude=math.radians(4.0), max_roll_amplitude=math.radians(2.0),
                    low_obstacle_prob=0.5)

from benchmarks._profile import traced  # noqa: E402
from jaxnav.config import preset  # noqa: E402
from jaxnav.dqn import with_moving_obstacles  # noqa: E402
from jaxnav.vec import VecEnv  # noqa: E402


def bench(vehicle, num_envs, decisions=20, repeats=3, reset_fraction=1.0, scan_history=0, encounter_prob=0.0,
          drifting_prob=None, sensor_model=False, scan_memory=None, profile_dir=None):
    env = VecEnv.make(vehicle, scan_history=scan_history, sensor_model=sensor_model, scan_memory=scan_memory)
    params = with_moving_obstacles(env.default_params, preset("fast", encounter_prob=encounter_prob,
                                                               drifting_prob=drifting_prob))
    if sensor_model:
        noisy = params.vehicle.lidar._replace(noise_std=0.03, dropout_prob=0.02, dropout_nan=1.0)
        params = params.replace(vehicle=params.vehicle._replace(lidar=noisy),
                                **{k: jax.numpy.float32(v) for k, v in FULL_SENSORS.items()})
    num_resets = max(1, math.ceil(reset_fraction * num_envs))

    def run(keys, state):
        def body(carry, k):
            state = carry
            k_a, k_s = jax.random.split(k)
            actions = jax.random.randint(k_a, (num_envs,), 0, 5)
            _, state, reward, _, _, info = env.batch_step(k_s, state, actions, params, num_resets)
            return state, reward.mean()

        return jax.lax.scan(body, state, keys)

    reset_keys = jax.random.split(jax.random.key(0), num_envs)
    _, state = jax.jit(jax.vmap(env.env.reset, (0, None)))(reset_keys, params)
    keys = jax.random.split(jax.random.key(1), decisions)
    t0 = time.perf_counter()
    fn = jax.jit(run).lower(keys, state).compile()
    state, _ = jax.block_until_ready(fn(keys, state))
    compile_s = time.perf_counter() - t0
    memory = fn.memory_analysis()
    best = float("inf")
    for r in range(repeats):
        keys = jax.random.split(jax.random.key(2 + r), decisions)
        t0 = time.perf_counter()
        state, _ = jax.block_until_ready(fn(keys, state))
        best = min(best, time.perf_counter() - t0)
    top_ops = None
    if profile_dir:
        keys = jax.random.split(jax.random.key(2 + repeats), decisions)
        (state, _), top_ops = traced(lambda: fn(keys, state), os.path.join(profile_dir, f"{vehicle}_{num_envs}"))
    control_steps = num_envs * decisions * env.agent_period_steps
    state_bytes = sum(x.nbytes for x in jax.tree.leaves(state))
    return {"vehicle": vehicle, "num_envs": num_envs, "sensor_model": sensor_model,
            "scan_memory": env.env.scan_memory, "scan_history": scan_history,
            "encounter_prob": encounter_prob,
            "drifting_prob": drifting_prob, "resets_per_decision": num_resets, "control_steps_per_s": control_steps / best,
            "decisions_per_s": num_envs * decisions / best, "compile_plus_first_run_s": compile_s,
            "run_s": best, "state_bytes_per_env": state_bytes / num_envs, "profile_top_ops": top_ops,
            # XLA's own account of the compiled program: inputs + outputs + temporaries.
            "peak_bytes_per_env": None if memory is None else (
                memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes
                - memory.alias_size_in_bytes) / num_envs}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vehicles", nargs="+", default=["agv", "wamv"])
    parser.add_argument("--envs", nargs="+", type=int, default=[1, 256, 1024, 4096, 16384])
    parser.add_argument("--decisions", type=int, default=20)
    parser.add_argument("--reset-fraction", type=float, default=1 / 16)
    parser.add_argument("--scan-history", type=int, default=0)
    parser.add_argument("--encounter-prob", type=float, default=0.0)
    parser.add_argument("--drifting-prob", type=float, default=None)
    parser.add_argument("--sensor-model", action="store_true")
    parser.add_argument("--scan-memory", type=int, default=None)
    parser.add_argument("--profile", default=None, metavar="DIR")
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for v in args.vehicles:
        for n in args.envs:
            r = bench(v, n, args.decisions, reset_fraction=args.reset_fraction, scan_history=args.scan_history,
                      encounter_prob=args.encounter_prob, drifting_prob=args.drifting_prob,
                      sensor_model=args.sensor_model, scan_memory=args.scan_memory,
                      profile_dir=args.profile)
            rows.append(r)
            print(f"{v:5s} envs={n:6d} {r['control_steps_per_s']:12,.0f} control-steps/s  "
                  f"compile+first={r['compile_plus_first_run_s']:.1f}s  state={r['state_bytes_per_env']:.0f} B/env  "
                  f"peak={(r['peak_bytes_per_env'] or float('nan')) / 1024:.1f} KiB/env",
                  flush=True)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": str(jax.devices()[0]),
           "jax": jax.__version__, "results": rows}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()

"""DQN over thousands of batched environments, one jitted program per chunk.

``make_train(config)`` returns ``train(key) -> (TrainState, metrics)``; ``Trainer`` is
the same machinery split into ``init`` and ``run_chunk`` so that the CLI's host loop
(``jaxnav.train``) can show progress, log and checkpoint between chunks.

One iteration (inside ``lax.scan``, vmapped over seeds):
    epsilon-greedy actions for all N envs -> one decision of every env (auto-reset) ->
    transitions into the replay -> ``updates_per_iteration`` gradient steps on uniform
    minibatches -> target update when its period boundary is crossed.

Transitions (obs, action, reward, next_obs, discount), TD target = reward + discount x
max Q_target(next_obs):
    ``transitions="agent"`` (default): from one decision where the agent really was in
        command (Algorithm 1's gate open at the tick) to the next one, as a semi-MDP
        option: reward = the discounted sum of the rewards in between, discount =
        gamma ** k over the k decisions in between. Decisions where the gate is closed
        do not depend on the agent's action, so they are not transitions of its own.
    ``transitions="decision"``: every decision (discount gamma). With ``ask_always``
        the two coincide.
The discount is 0 after a termination; a time-limit truncation still bootstraps from
the true final observation (``info['final_obs']``), never from the next episode's reset.

Counters: ``env_steps`` counts agent decisions summed over the envs of one seed (one
decision = ``agent_period_steps`` control steps of 0.1 s); ``updates`` counts gradient
steps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from . import replay as R
from .env import NUM_ACTIONS, MixedEnv, NavEnv

LOSSES = ("huber", "mse")
OPTIMIZERS = ("adam", "rmsprop")
EPSILON_SCHEDULES = ("linear", "per_episode")
LR_SCHEDULES = ("constant", "linear")
TRANSITIONS = ("agent", "decision")
DOMAINS = ("agv", "asv", "both")
# Name of the vmap axis over seeds: the env agrees its batch-level conds over it.
SEED_AXIS = "seeds"
# "both": the batch split between the ground robot and the WAM-V (MixedEnv).
VEHICLES_BY_DOMAIN = {"agv": ("agv",), "asv": ("wamv", "otter", "bream"), "both": ("agv+wamv",)}


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Every number of a run. Frozen: ``dataclasses.replace`` makes a modified copy."""

    domain: str = "agv"
    vehicle: str = "agv"
    # 512, not 256: the same decisions in half the iterations (replay ratio 2 instead of 4)
    # ran 549k against 416k control-steps/s (benchmarks/train_throughput.py) and still
    # completed the four built-in missions with seeds 0, 1 and 2 (39.9-40.8 s wall against
    # 49 s); competent (benchmarks/time_to_competence.py) at 15.0 s against 14.0 s.
    num_envs: int = 512
    total_steps: int = 1_536_000  # agent decisions summed over the envs (per seed)
    num_seeds: int = 1
    seed: int = 0
    # network
    hidden: tuple = (64, 64)
    dropout: float = 0.0
    dueling: bool = False
    double: bool = True
    # optimisation
    loss: str = "huber"
    optimizer: str = "adam"
    learning_rate: float = 3e-4  # 1e-3 was competent once then unstable (time_to_competence)
    rmsprop_decay: float = 0.9
    # "linear" decays to lr_end_fraction x lr over the run: with a constant rate the greedy
    # policy's validation success fell from 1.0 to 0.66 by the end of the default run
    # (training collision rate 0.06 -> 0.50); with the decay it stays at 0.97-1.0 (seeds 0-2).
    lr_schedule: str = "linear"
    lr_end_fraction: float = 0.1
    max_grad_norm: float = 10.0
    gamma: float = 0.99
    batch_size: int = 256
    # A third of the default run's transitions. Measured (default run, seed 0): with 131,072
    # (the last ~2 % of the data) the policy peaked by 40 % of training and then degraded
    # (training collision rate 0.48 over the last 20 chunks, an arena collision in eval);
    # with 1,048,576: 0.23 and every ground mission completed. Polyak tau 0.005 (0.67) and
    # lr 1e-4 (slower) did not help.
    buffer_size: int = 1_048_576
    learning_starts: int = 10_000  # decisions collected before the first update
    updates_per_iteration: int = 4  # replay ratio = updates * batch / num_envs
    target_update_every: int = 250  # gradient steps between target updates
    tau: float = 1.0  # 1: hard copy; < 1: Polyak averaging at each target update
    # exploration
    epsilon_schedule: str = "linear"
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_fraction: float = 0.3  # linear: share of total_steps to reach epsilon_end
    epsilon_decay: float = 0.99  # per_episode: epsilon *= decay at each episode of an env
    # environment
    # Agent consulted only while the gate is open, as on the vehicle: measured to train better
    # (benchmarks/time_to_competence.py; see the README) than commanding at every decision.
    ask_always: bool = False
    transitions: str = "agent"  # "agent" (semi-MDP between agent decisions) or "decision"
    agent_period_steps: int = 5  # control steps per decision (2 Hz at 10 Hz control)
    max_control_steps: int = 3000  # per training episode (5 min); the paper used 6,000
    scenarios: tuple = ()  # fixed layouts mixed into resets (built-in names or JSON paths); () = the domain's built-ins
    generator_prob: float = 0.75  # share of resets drawing a procedural layout instead
    # Fresh layouts drawn per decision, as a share of num_envs (optimistic resets,
    # NavEnv.batch_step): a reset costs about a decision; 1/16 still exceeds the envs
    # that finish per decision in the default run (at most ~5 of 256 measured).
    reset_fraction: float = 0.0625
    # loop
    iterations_per_chunk: int = 100
    checkpoint_every: int = 250_000  # decisions; fired when a chunk crosses the boundary
    keep_checkpoints: int = 3
    # Randomised episodes per built-in mission in eval.json: with none colliding, the
    # Wilson 95 % upper bound on the collision rate is 3.7 % at 100 (49 % at 4).
    eval_episodes: int = 100
    validate_every: int = 2  # chunks between validations on procedural layouts (0: off, export the last)
    validation_layouts: int = 32
    devices: int = 0  # 0: all devices (of every process under jax.distributed); the env batch is split over them

    @property
    def vehicles(self) -> tuple:
        """The vehicle presets trained on: ('agv',) or, for domain 'both', ('agv', 'wamv')."""
        return tuple(str(self.vehicle).split("+"))

    def validate(self) -> "TrainConfig":
        problems = []
        if self.domain not in DOMAINS:
            problems.append(f"domain {self.domain!r} is not one of {DOMAINS}")
        elif self.vehicle not in VEHICLES_BY_DOMAIN[self.domain]:
            problems.append(f"vehicle {self.vehicle!r} is not a {self.domain} vehicle "
                            f"({', '.join(VEHICLES_BY_DOMAIN[self.domain])})")
        for name in ("num_envs", "total_steps", "num_seeds", "batch_size", "buffer_size", "iterations_per_chunk",
                     "updates_per_iteration", "target_update_every", "agent_period_steps", "max_control_steps",
                     "checkpoint_every", "keep_checkpoints"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                problems.append(f"{name} must be a positive integer, got {value!r}")
        for name in ("learning_starts", "eval_episodes", "devices", "seed", "validate_every", "validation_layouts"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                problems.append(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("dueling", "double", "ask_always"):
            if not isinstance(getattr(self, name), bool):
                problems.append(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not self.hidden or any(not isinstance(w, int) or w < 1 for w in self.hidden):
            problems.append(f"hidden must be a non-empty tuple of positive layer widths, got {self.hidden!r}")
        checks = [("loss", LOSSES), ("optimizer", OPTIMIZERS), ("epsilon_schedule", EPSILON_SCHEDULES),
                  ("lr_schedule", LR_SCHEDULES), ("transitions", TRANSITIONS)]
        for name, allowed in checks:
            if getattr(self, name) not in allowed:
                problems.append(f"{name} {getattr(self, name)!r} is not one of {allowed}")
        ranges = [("dropout", 0.0, 0.95), ("generator_prob", 0.0, 1.0), ("reset_fraction", 1e-9, 1.0),
                  ("gamma", 0.0, 1.0), ("tau", 1e-6, 1.0), ("epsilon_start", 0.0, 1.0),
                  ("epsilon_end", 0.0, 1.0), ("epsilon_fraction", 1e-9, 1.0), ("epsilon_decay", 0.0, 1.0),
                  ("rmsprop_decay", 0.0, 1.0), ("lr_end_fraction", 0.0, 1.0)]
        for name, lo, hi in ranges:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not (lo <= value <= hi) or not math.isfinite(value):
                problems.append(f"{name} must be in [{lo}, {hi}], got {value!r}")
        if len(self.vehicles) > 1 and isinstance(self.num_envs, int) and self.num_envs % len(self.vehicles):
            problems.append(f"num_envs {self.num_envs} must be divisible by the {len(self.vehicles)} vehicles "
                            f"of {self.vehicle!r}")
        if len(self.vehicles) > 1 and self.scenarios:
            problems.append("scenarios cannot be given for domain 'both' (each vehicle trains on its own built-ins)")
        for name in ("learning_rate", "max_grad_norm"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                problems.append(f"{name} must be a positive number, got {value!r}")
        if problems:
            raise ValueError("invalid training config: " + "; ".join(problems))
        return self

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> "TrainConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown training config keys: {', '.join(unknown)}")
        data = dict(data)
        for name in ("hidden", "scenarios"):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data).validate()

    def digest(self) -> str:
        """SHA-256 of the canonical JSON: names a config in exports and checkpoints."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()


PRESETS = {
    # What learns fastest on this machine (benchmarks/time_to_competence.py).
    "fast": TrainConfig(),
    # The paper / ROBOTIS TurtleBot3 DQN: 3 ReLU layers of 64, dropout 0.2, linear head,
    # RMSprop 2.5e-4 rho 0.9, batch 64, MSE, hard target copy every 2,000 updates,
    # epsilon 1.0 x0.99 per episode to 0.05, episodes of 6,000 control steps.
    "paper": TrainConfig(hidden=(64, 64, 64), dropout=0.2, double=False, loss="mse", optimizer="rmsprop",
                         learning_rate=2.5e-4, lr_schedule="constant", batch_size=64, updates_per_iteration=1,
                         target_update_every=2000,
                         epsilon_schedule="per_episode", max_control_steps=6000, learning_starts=64),
}


def preset(name: str, **overrides) -> TrainConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return dataclasses.replace(PRESETS[name], **overrides).validate()


# ----------------------------------------------------------------------------- network


class QNetwork(nn.Module):
    """obs (..., D) -> Q (..., A). ReLU Dense layers, dropout after the last hidden layer
    (where ROBOTIS put it), a linear head or a dueling head (V + A - mean A). Layer names
    match ``jaxnav.qnet``, which runs the same network on NumPy."""

    hidden: Sequence[int] = (64, 64)
    num_actions: int = NUM_ACTIONS
    dropout: float = 0.0
    dueling: bool = False

    @nn.compact
    def __call__(self, x, deterministic: bool = True):
        for i, width in enumerate(self.hidden):
            x = nn.relu(nn.Dense(width, name=f"hidden_{i}")(x))
        if self.dropout > 0.0:
            x = nn.Dropout(self.dropout, deterministic=deterministic)(x)
        if self.dueling:
            value = nn.Dense(1, name="value")(x)
            advantage = nn.Dense(self.num_actions, name="advantage")(x)
            return value + advantage - jnp.mean(advantage, axis=-1, keepdims=True)
        return nn.Dense(self.num_actions, name="head")(x)


def make_network(config: TrainConfig) -> QNetwork:
    return QNetwork(hidden=tuple(config.hidden), dropout=float(config.dropout), dueling=bool(config.dueling))


def make_optimizer(config: TrainConfig):
    lr = config.learning_rate
    if config.lr_schedule == "linear":
        # Over every gradient step of the run (the optimiser's own count, so resumable).
        iterations = -(-config.total_steps // config.num_envs)
        lr = optax.linear_schedule(lr, lr * config.lr_end_fraction, max(iterations * config.updates_per_iteration, 1))
    if config.optimizer == "adam":
        opt = optax.adam(lr)
    else:
        opt = optax.rmsprop(lr, decay=config.rmsprop_decay)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), opt)


def crossed(old, new, every):
    """A periodic event fires when a counter moves past a multiple of ``every``."""
    return (new // every) > (old // every)


def td_loss(network: QNetwork, config: TrainConfig, params, target_params, batch, key):
    """Mean loss over a minibatch of transitions, and the mean max-Q of the batch."""
    q = network.apply(params, batch["obs"], deterministic=False, rngs={"dropout": key})
    q_taken = jnp.take_along_axis(q, batch["action"][:, None], axis=1)[:, 0]
    q_next_target = network.apply(target_params, batch["next_obs"])
    if config.double:
        best = jnp.argmax(network.apply(params, batch["next_obs"]), axis=1)
        next_value = jnp.take_along_axis(q_next_target, best[:, None], axis=1)[:, 0]
    else:
        next_value = jnp.max(q_next_target, axis=1)
    target = batch["reward"] + batch["discount"] * jax.lax.stop_gradient(next_value)
    error = q_taken - target
    loss = optax.huber_loss(error).mean() if config.loss == "huber" else jnp.mean(0.5 * error ** 2)
    return loss, jnp.mean(jnp.max(q, axis=1))


def sgd_step(network, optimizer, config: TrainConfig, carry, batch, key):
    """One gradient step and the target update it may trigger.

    carry = (params, target_params, opt_state, updates) -> (new carry, loss).
    """
    params, target_params, opt_state, updates = carry
    (loss, _), grads = jax.value_and_grad(td_loss, argnums=2, has_aux=True)(
        network, config, params, target_params, batch, key)
    step, opt_state = optimizer.update(grads, opt_state, params)
    params = optax.apply_updates(params, step)
    new_updates = updates + 1
    sync = crossed(updates, new_updates, config.target_update_every)
    target_new = optax.incremental_update(params, target_params, config.tau)
    target_params = jax.tree.map(lambda t, n: jnp.where(sync, n, t), target_params, target_new)
    return (params, target_params, opt_state, new_updates), loss


# ----------------------------------------------------------------------------- state


@struct.dataclass
class TrainState:
    params: object
    target_params: object
    opt_state: object
    buffer: R.Replay
    env_state: object  # EnvState batched over envs
    obs: jax.Array  # (N, D)
    episodes: jax.Array  # (N,) int32 finished episodes per env (the paper's epsilon decay)
    pending: "Pending"  # per env: the transition opened at its last agent decision
    key: jax.Array
    env_steps: jax.Array  # () int32 decisions so far (sum over envs)
    updates: jax.Array  # () int32 gradient steps so far


class Pending(NamedTuple):
    """Per env (N,): the transition opened by the last agent decision, still accumulating."""

    obs: jax.Array  # (N, D)
    action: jax.Array  # (N,) int32
    ret: jax.Array  # (N,) discounted reward since that decision
    discount: jax.Array  # (N,) gamma ** decisions since that decision
    valid: jax.Array  # (N,) bool, a decision is open


def agent_transitions(pending: Pending, obs, action, reward, final_obs, terminated, done, decided, gamma):
    """One decision of every env -> (rows field -> (2N, ...), valid (2N,), new Pending).

    obs (N, D): the observation the decision was taken on; decided (N,): the agent was in
    command (its action took effect). A decision closes the open transition at ``obs``
    (row 1) and opens its own; a decision without the agent adds its reward to the open
    one. An episode end closes the open transition at ``final_obs`` (row 2), with
    discount 0 after a termination (bootstrapped after a truncation).
    """
    closing = pending.valid & decided
    row1 = {"obs": pending.obs, "action": pending.action, "reward": pending.ret, "next_obs": obs,
            "discount": pending.discount}
    opened = Pending(obs=jnp.where(decided[:, None], obs, pending.obs),
                     action=jnp.where(decided, action, pending.action),
                     ret=jnp.where(decided, reward, pending.ret + pending.discount * reward),
                     discount=jnp.where(decided, gamma, pending.discount * gamma),
                     valid=pending.valid | decided)
    ending = opened.valid & done
    row2 = {"obs": opened.obs, "action": opened.action, "reward": opened.ret, "next_obs": final_obs,
            "discount": opened.discount * (1.0 - terminated.astype(jnp.float32))}
    rows = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), row1, row2)
    # What an invalid pending accumulates is never emitted: a decision overwrites it.
    return rows, jnp.concatenate([closing, ending]), opened._replace(valid=opened.valid & ~done)


class Trainer:
    """Builds the env, network, optimiser, buffer and the jitted chunk of one config."""

    def __init__(self, config: TrainConfig):
        self.config = config.validate()
        if len(config.vehicles) > 1:
            self.env = MixedEnv(config.vehicles, agent_period_steps=config.agent_period_steps)
        else:
            self.env = NavEnv(config.vehicle, agent_period_steps=config.agent_period_steps,
                              builtins=list(config.scenarios) or None)
        self.env_params = self.env.default_params(ask_always=1.0 if config.ask_always else 0.0,
                                                  max_control_steps=config.max_control_steps,
                                                  generator_prob=float(config.generator_prob))
        self.network = make_network(config)
        self.optimizer = make_optimizer(config)
        self.obs_size = self.env.observation_size
        self.buffer_capacity = R.capacity_for(config.buffer_size, config.num_envs)
        self.steps_per_chunk = config.num_envs * config.iterations_per_chunk
        self.num_resets = max(1, math.ceil(config.reset_fraction * config.num_envs))
        self.num_chunks = -(-config.total_steps // self.steps_per_chunk)
        # Every device of every process (jax.distributed): the env batch is split over all
        # of them, parameters and the replay are replicated, gradients are averaged by XLA.
        devices = jax.devices()
        count = len(devices) if config.devices == 0 else config.devices
        if count > len(devices):
            raise ValueError(f"devices={count} but only {len(devices)} devices are present")
        if jax.process_count() > 1 and count != len(devices):
            raise ValueError(f"devices={count}: a run over {jax.process_count()} processes uses all "
                             f"{len(devices)} devices (devices=0)")
        if config.num_envs % count:
            raise ValueError(f"num_envs={config.num_envs} must be divisible by the {count} devices used")
        self.mesh = (jax.make_mesh((count,), ("envs",), axis_types=(jax.sharding.AxisType.Auto,),
                                   devices=devices[:count]) if count > 1 else None)
        init = jax.vmap(self._init_one)
        if self.mesh is None:
            self._init = jax.jit(init)
            self._chunk = jax.jit(self._chunk_impl, donate_argnums=0)
        else:
            # Explicit shardings in and out: with several processes no array may be left
            # for XLA to place, and metrics must come back replicated to be read on each host.
            shapes = jax.eval_shape(init, jax.ShapeDtypeStruct((config.num_seeds, 2), jnp.uint32))
            self.state_shardings = self._state_shardings(shapes)
            replicated = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec())
            self._init = jax.jit(init, in_shardings=replicated, out_shardings=self.state_shardings)
            self._chunk = jax.jit(self._chunk_impl, donate_argnums=0, in_shardings=(self.state_shardings,),
                                  out_shardings=(self.state_shardings, replicated))

    # ------------------------------------------------------------------ sharding

    ENV_FIELDS = ("env_state", "obs", "episodes", "pending")

    def _state_shardings(self, state: "TrainState") -> "TrainState":
        """Per-leaf shardings: env fields split on axis 1 (after seeds), the rest replicated."""
        split = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec(None, "envs"))
        replicated = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec())
        return state.replace(**{f.name: jax.tree.map(lambda _: split if f.name in self.ENV_FIELDS else replicated,
                                                     getattr(state, f.name))
                                for f in dataclasses.fields(state)})

    def _env_sharded(self, tree):
        """Split the env axis (axis 1, after seeds) over the devices; everything else replicated."""
        if self.mesh is None:
            return tree
        spec = jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec(None, "envs"))
        return jax.tree.map(lambda x: jax.lax.with_sharding_constraint(x, spec), tree)

    def _constrain(self, state: TrainState) -> TrainState:
        if self.mesh is None:
            return state
        env_state, obs, episodes, pending = self._env_sharded((state.env_state, state.obs, state.episodes,
                                                                state.pending))
        return state.replace(env_state=env_state, obs=obs, episodes=episodes, pending=pending)

    # ------------------------------------------------------------------ init

    def seed_keys(self, key):
        """(num_seeds,) keys: seed s uses fold_in(key, s), so seeds differ in network init and exploration."""
        return jax.vmap(lambda s: jax.random.fold_in(key, s))(jnp.arange(self.config.num_seeds))

    def _init_one(self, key) -> TrainState:
        k_net, k_env, k_loop = jax.random.split(key, 3)
        dummy = jnp.zeros((1, self.obs_size), jnp.float32)
        params = self.network.init(k_net, dummy)
        obs, env_state = self.env.batch_reset(k_env, self.config.num_envs, self.env_params)
        item = {"obs": obs[0], "action": jnp.int32(0), "reward": jnp.float32(0.0), "next_obs": obs[0],
                "discount": jnp.float32(0.0)}
        n = self.config.num_envs
        pending = Pending(obs=jnp.zeros_like(obs), action=jnp.zeros(n, jnp.int32), ret=jnp.zeros(n, jnp.float32),
                          discount=jnp.ones(n, jnp.float32), valid=jnp.zeros(n, bool))
        return TrainState(params=params, target_params=params, opt_state=self.optimizer.init(params),
                          buffer=R.init(item, self.buffer_capacity), env_state=env_state, obs=obs,
                          episodes=jnp.zeros(self.config.num_envs, jnp.int32), pending=pending, key=k_loop,
                          env_steps=jnp.int32(0), updates=jnp.int32(0))

    def init(self, key) -> TrainState:
        """All seeds' initial states (leading axis = seed) from one key."""
        keys = self.seed_keys(key)
        # A host array (the same on every process) enters a multi-process program as a
        # replicated value; a committed single-device array would not.
        return self._init(keys if self.mesh is None else np.asarray(jax.device_get(keys)))

    # ------------------------------------------------------------------ one iteration

    def epsilon(self, state: TrainState):
        """(N,) exploration rate of each env."""
        c = self.config
        if c.epsilon_schedule == "per_episode":
            eps = c.epsilon_start * c.epsilon_decay ** state.episodes.astype(jnp.float32)
            return jnp.maximum(eps, c.epsilon_end)
        frac = jnp.minimum(state.env_steps / (c.epsilon_fraction * c.total_steps), 1.0)
        eps = c.epsilon_start + (c.epsilon_end - c.epsilon_start) * frac
        return jnp.full(state.episodes.shape, eps, jnp.float32)

    def act(self, state: TrainState, k_explore, k_random):
        """Epsilon-greedy for the N envs of one seed -> (Q (N, A), epsilon (N,), actions (N,))."""
        c = self.config
        q = self.network.apply(state.params, state.obs)
        eps = self.epsilon(state)
        explore = jax.random.uniform(k_explore, (c.num_envs,)) < eps
        random_actions = jax.random.randint(k_random, (c.num_envs,), 0, NUM_ACTIONS)
        return q, eps, jnp.where(explore, random_actions, jnp.argmax(q, axis=1)).astype(jnp.int32)

    def learn(self, buffer: R.Replay, learner, key, enabled=True):
        """``updates_per_iteration`` gradient steps on uniform minibatches of ``buffer``;
        learner = (params, target_params, opt_state, updates), kept as is where not
        ``enabled``. -> (new learner, losses (updates_per_iteration,))."""
        c = self.config
        keys = jax.vmap(jax.random.split)(jax.random.split(key, c.updates_per_iteration))
        # Every minibatch is gathered before the first gradient step (the same rows as
        # sampling inside the loop: the buffer does not change during it): one gather of
        # updates x batch rows outside the loop made a 256-env chunk 17 % faster (346k ->
        # 405k control-steps/s, benchmarks/train_throughput.py) with bit-identical weights.
        batches = jax.vmap(lambda k: R.sample(buffer, k, c.batch_size))(keys[:, 0])

        def update(carry, xs):
            batch, k_drop = xs
            new, loss = sgd_step(self.network, self.optimizer, c, carry, batch, k_drop)
            return jax.tree.map(lambda a, b: jnp.where(enabled, b, a), carry, new), loss

        return jax.lax.scan(update, learner, (batches, keys[:, 1]))

    def _iteration(self, state: TrainState):
        c = self.config
        key, k_explore, k_random, k_step, k_update = jax.random.split(state.key, 5)
        q, eps, actions = self.act(state, k_explore, k_random)
        obs, env_state, reward, terminated, truncated, info = self.env.batch_step(
            k_step, state.env_state, actions, self.env_params, self.num_resets, axis_names=(SEED_AXIS,))
        done = info["done"]
        decided = info["agent_active"] if c.transitions == "agent" else jnp.ones_like(done)
        rows, valid, pending = agent_transitions(state.pending, state.obs, actions, reward, info["final_obs"],
                                                 terminated, done, decided, c.gamma)
        buffer = R.add_masked(state.buffer, rows, valid)
        env_steps = state.env_steps + c.num_envs
        learn = (env_steps >= max(c.learning_starts, c.batch_size)) & (buffer.size >= c.batch_size)
        (params, target_params, opt_state, updates), losses = self.learn(
            buffer, (state.params, state.target_params, state.opt_state, state.updates), k_update, learn)
        episode = info["episode"]
        success = episode.completed & ~episode.collided
        metrics = {
            "episodes": jnp.sum(done), "return_sum": jnp.sum(jnp.where(done, episode.ret, 0.0)),
            "successes": jnp.sum(done & success), "collisions": jnp.sum(done & episode.collided),
            "waypoints": jnp.sum(jnp.where(done, episode.waypoints, 0)),
            "length_sum": jnp.sum(jnp.where(done, episode.length, 0)),
            "loss": jnp.where(learn, jnp.mean(losses), 0.0), "max_q": jnp.mean(jnp.max(q, axis=1)),
            "epsilon": jnp.mean(eps), "updates_done": learn.astype(jnp.int32) * c.updates_per_iteration,
        }
        new_state = TrainState(params=params, target_params=target_params, opt_state=opt_state, buffer=buffer,
                               env_state=env_state, obs=obs, episodes=state.episodes + done.astype(jnp.int32),
                               pending=pending, key=key, env_steps=env_steps, updates=updates)
        return new_state, metrics

    def _chunk_impl(self, state: TrainState):
        def body(s, _):
            s, m = jax.vmap(self._iteration, axis_name=SEED_AXIS)(s)
            return self._constrain(s), m

        state, per_iteration = jax.lax.scan(body, self._constrain(state), None, self.config.iterations_per_chunk)
        summed = {k: per_iteration[k].sum(0) for k in ("episodes", "return_sum", "successes", "collisions",
                                                        "waypoints", "length_sum", "updates_done")}
        learned = jnp.maximum((per_iteration["loss"] != 0).sum(0), 1)
        summed["loss"] = per_iteration["loss"].sum(0) / learned
        summed["max_q"] = per_iteration["max_q"].mean(0)
        summed["epsilon"] = per_iteration["epsilon"][-1]
        return state, summed

    def run_chunk(self, state: TrainState):
        """One jitted chunk (``iterations_per_chunk`` iterations of every seed). The input
        state is donated: do not reuse it."""
        return self._chunk(state)

    def greedy_params(self, state: TrainState, seed: int = 0):
        return jax.tree.map(lambda x: x[seed], state.params)


_TRAINERS: dict = {}


def trainer_for(config: TrainConfig) -> Trainer:
    """A cached Trainer per config, so that runs of one config in a process compile once."""
    if config not in _TRAINERS:
        _TRAINERS[config] = Trainer(config)
    return _TRAINERS[config]


def make_train(config: TrainConfig):
    """-> ``train(key) -> (final TrainState, list of per-chunk metric dicts)``, no I/O."""
    trainer = trainer_for(config)

    def train(key):
        state = trainer.init(key)
        history = []
        for _ in range(trainer.num_chunks):
            state, metrics = trainer.run_chunk(state)
            history.append(jax.device_get(metrics))
        return state, history

    train.trainer = trainer
    return train

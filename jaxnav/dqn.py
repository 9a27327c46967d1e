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
With ``n_step`` n > 1, n such transitions in a row become one (``chain_transitions``):
reward r_1 + d_1 r_2 + ... + d_1 ... d_{n-1} r_n, discount d_1 ... d_n, bootstrapped
from the n-th one's next observation; an episode end closes every open chain there.

With ``overlap`` K > 0 (the default, 20) on one CPU device, the two halves of an
iteration (acting and stepping the envs; replay insert and gradient steps) become two
programs that run side by side from two threads, a segment of gcd(K,
iterations_per_chunk) iterations at a time (several devices or a GPU: in step): the
actors act on the weights the segment starts with, while the learner takes the
transitions of the segment before. Its learning is the in-step trainer's one segment
late (tested), and a chunk of the default config takes about two thirds of the time
(README, "Trainer speed").

Counters: ``env_steps`` counts agent decisions summed over the envs of one seed (one
decision = ``agent_period_steps`` control steps of 0.1 s); ``updates`` counts gradient
steps.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
from typing import NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from . import replay as R
from .config import TrainConfig
from .env import NUM_ACTIONS
from .policy_file import PolicyError, load_policy
from .qnet import flatten_flax_params
from .vec import MixedEnv, VecEnv

# Name of the vmap axis over seeds: the env agrees its batch-level conds over it.
SEED_AXIS = "seeds"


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


def learning_rate(config: TrainConfig):
    """The learning rate: a float, or an optax schedule of the gradient-step count."""
    lr = config.learning_rate
    if config.lr_schedule == "linear":
        # Over every gradient step of the run (the optimiser's own count, so resumable).
        iterations = -(-config.total_steps // config.num_envs)
        lr = optax.linear_schedule(lr, lr * config.lr_end_fraction, max(iterations * config.updates_per_iteration, 1))
    return lr


def make_optimizer(config: TrainConfig):
    lr = learning_rate(config)
    if config.optimizer == "adam":
        opt = optax.adam(lr)
    else:
        opt = optax.rmsprop(lr, decay=config.rmsprop_decay)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), opt)


def crossed(old, new, every):
    """A periodic event fires when a counter moves past a multiple of ``every``."""
    return (new // every) > (old // every)


def td_loss(network: QNetwork, config: TrainConfig, params, target_params, batch, key, online_target=False):
    """Mean loss over a minibatch of transitions, and the mean max-Q of the batch.
    ``online_target``: the TD target bootstraps from the online network itself (ROBOTIS's
    first gradient steps), not the target network."""
    q = network.apply(params, batch["obs"], deterministic=False, rngs={"dropout": key})
    q_taken = jnp.take_along_axis(q, batch["action"][:, None], axis=1)[:, 0]
    bootstrap = target_params if online_target is False else jax.tree.map(
        lambda o, t: jnp.where(online_target, o, t), params, target_params)
    q_next_target = network.apply(bootstrap, batch["next_obs"])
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
        network, config, params, target_params, batch, key,
        updates < config.online_bootstrap_steps if config.online_bootstrap_steps else False)
    step, opt_state = optimizer.update(grads, opt_state, params)
    params = optax.apply_updates(params, step)
    new_updates = updates + 1
    # With target_sync "episode" the copy happens in the iteration, at episode ends.
    sync = crossed(updates, new_updates, config.target_update_every) & (config.target_sync == "updates")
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
    # per env: the n-step transitions still open (``Chains``); None for one-step DQN, whose
    # compiled program is then the one it was before n-step returns existed
    chains: object = None
    # ``overlap`` only: the actors' last segment, which the learner takes next (``Inflight``,
    # leading axis = iteration); None otherwise, so that run folders of before still resume
    inflight: object = None
    # ``hazard_fraction`` > 0 only: a second replay of the transitions that end in a
    # collision (``R.Replay``); None otherwise
    hazard: object = None


class Inflight(NamedTuple):
    """What one iteration's actors hand the learner (per seed; stacked over a segment's
    iterations under ``overlap``)."""

    rows: dict  # field -> (R, ...) transitions closed at this decision (R = 2N, or 2N n_step)
    valid: jax.Array  # (R,) bool, the row is a transition
    any_done: jax.Array  # () bool, an env's episode ended (target_sync "episode")
    env_steps: jax.Array  # () int32 decisions so far, this iteration's included
    key: jax.Array  # the iteration's key for its minibatches and dropout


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


class Chains(NamedTuple):
    """Per env (N, W) with W = n_step - 1: the transitions that have gathered fewer than n
    one-step transitions so far, newest first (slot k has k + 1)."""

    obs: jax.Array  # (N, W, D) the observation the chain's first decision was taken on
    action: jax.Array  # (N, W) int32 that decision
    ret: jax.Array  # (N, W) discounted reward so far
    discount: jax.Array  # (N, W) product of the one-step discounts so far
    valid: jax.Array  # (N, W) bool


def empty_chains(num_envs: int, n_step: int, obs_size: int) -> Chains:
    w = n_step - 1
    return Chains(obs=jnp.zeros((num_envs, w, obs_size), jnp.float32), action=jnp.zeros((num_envs, w), jnp.int32),
                  ret=jnp.zeros((num_envs, w), jnp.float32), discount=jnp.ones((num_envs, w), jnp.float32),
                  valid=jnp.zeros((num_envs, w), bool))


def chain_transitions(chains: Chains, row: dict, valid, end):
    """Feed one one-step transition per env (``row`` field -> (N, ...), ``valid`` (N,))
    to the open chains. -> (rows field -> (N (W + 1), ...), valid (N (W + 1),), new chains).

    Every open chain takes the transition's reward and discount; the transition opens a
    chain of its own; the chain that now holds n transitions is emitted, bootstrapped from
    the transition's next observation. Where ``end`` (N,) (the transition ends an episode),
    every chain is emitted there (its discount is the transition's: 0 after a termination)
    and none stays open. (An episode end without a transition has no open chain: a chain
    opens at an agent decision, whose pending transition the episode end then closes.)
    """
    w = chains.valid.shape[1]
    live = chains.valid & valid[:, None]
    ret = jnp.where(live, chains.ret + chains.discount * row["reward"][:, None], chains.ret)
    discount = jnp.where(live, chains.discount * row["discount"][:, None], chains.discount)
    obs = jnp.concatenate([row["obs"][:, None], chains.obs], axis=1)
    action = jnp.concatenate([row["action"][:, None], chains.action], axis=1)
    ret = jnp.concatenate([row["reward"][:, None], ret], axis=1)
    discount = jnp.concatenate([row["discount"][:, None], discount], axis=1)
    open_ = jnp.concatenate([valid[:, None], live], axis=1)  # (N, W + 1), newest first
    full = jnp.arange(w + 1)[None, :] == w
    emit = open_ & (full | end[:, None])
    n, d = obs.shape[0], obs.shape[-1]
    rows = {"obs": obs.reshape(n * (w + 1), d), "action": action.reshape(-1), "reward": ret.reshape(-1),
            "next_obs": jnp.broadcast_to(row["next_obs"][:, None], obs.shape).reshape(n * (w + 1), d),
            "discount": discount.reshape(-1)}
    shifted = Chains(obs=obs[:, :w], action=action[:, :w], ret=ret[:, :w], discount=discount[:, :w],
                     valid=open_[:, :w])
    kept = jax.tree.map(lambda new, old: jnp.where(valid.reshape((-1,) + (1,) * (new.ndim - 1)), new, old),
                        shifted, chains)
    return rows, emit.reshape(-1), kept._replace(valid=kept.valid & ~end[:, None])


def initial_params(path: str, network: QNetwork, obs_size: int) -> dict:
    """A policy file's weights as ``network``'s Flax params, to start training from
    (fine-tuning). A policy that reads fewer inputs (a shorter scan history: the extra
    inputs follow Eq. 6 and its scan) gets zero weights for the rest, so it starts out
    acting exactly as it did. ValueError (a PolicyError) names a file or layer that does
    not fit."""
    weights, _ = load_policy(path)
    shapes = flatten_flax_params(jax.eval_shape(network.init, jax.random.key(0), jnp.zeros((1, obs_size))))
    if sorted(weights) != sorted(shapes):
        raise PolicyError(f"init_policy {path}: layers {sorted(weights)} do not match this network's "
                          f"{sorted(shapes)} (hidden, dueling)")
    params = {}
    for name, shape in shapes.items():
        value = np.asarray(weights[name], np.float32)
        if name == "hidden_0/kernel" and value.shape[0] < shape.shape[0] and value.shape[1:] == shape.shape[1:]:
            value = np.concatenate([value, np.zeros((shape.shape[0] - value.shape[0],) + value.shape[1:],
                                                    np.float32)])
        if value.shape != shape.shape:
            raise PolicyError(f"init_policy {path}: {name} is {value.shape}, this network's is {shape.shape}")
        layer, leaf = name.split("/")
        params.setdefault(layer, {})[leaf] = value
    return {"params": params}


def with_moving_obstacles(params, config: TrainConfig):
    """The env's params with the config's moving obstacles in its procedural layouts:
    ``drifting_prob`` of the circles drifting and ``encounter_prob`` of the obstacles timed
    to meet the vehicle (crossing, head-on, overtaken: a third each), at
    ``obstacle_speed_fraction`` of the vehicle's cruise speed. Unset (None, 0): the
    generator's own numbers."""
    cruise = params.vehicle.frontseat.cruise_speed
    speed = config.obstacle_speed_fraction * cruise
    changes = {}
    if config.drifting_prob is not None:
        changes.update(moving_prob=config.drifting_prob, max_obstacle_speed=speed)
    if config.encounter_prob > 0:
        share = config.encounter_prob / 3.0
        changes.update(crossing_prob=share, head_on_prob=share, overtaking_prob=share, encounter_speed=speed,
                       vehicle_speed=cruise)
    changes = {k: jnp.asarray(v, jnp.float32) for k, v in changes.items()}
    return params.replace(generator=params.generator._replace(**changes)) if changes else params


def with_sensor_model(params, config: TrainConfig):
    """The env's params with the config's sensor randomisation (``sensor_model`` fields);
    the GPS sigma scales with each vehicle's LiDAR range (the agent sees ranges and
    distances in those units)."""
    if not config.sensor_model:
        return params
    f = lambda v: jnp.asarray(v, jnp.float32)
    return params.replace(
        gps_noise_std=f(config.gps_noise * params.vehicle.lidar.max_range),
        compass_noise_std=f(math.radians(config.compass_noise_deg)),
        obstacle_flicker=f(config.obstacle_flicker), short_sight_prob=f(config.short_sight_prob),
        spurious_echo_prob=f(config.spurious_echo_prob),
        max_pitch_amplitude=f(math.radians(config.max_pitch_deg)),
        max_roll_amplitude=f(math.radians(config.max_roll_deg)), low_obstacle_prob=f(config.low_obstacle_prob))


def with_release(params, config: TrainConfig):
    """The env's params without Algorithm 1's closing release unless ``closing_release``:
    trained with it (ground robot, seed 0), the default config's agent collided in 12-19 %
    of its last training episodes against 1-4 %, and did worse on the suite
    (``benchmarks/results/release``); the release is a runtime rule around the agent, used
    by evaluation and the vehicle as the preset sets it."""
    if config.closing_release:
        return params
    autonomy = params.vehicle.autonomy._replace(closing_speed=jnp.asarray(math.inf, jnp.float32))
    return params.replace(vehicle=params.vehicle._replace(autonomy=autonomy))


class Trainer:
    """Builds the env, network, optimiser, buffer and the jitted chunk of one config."""

    def __init__(self, config: TrainConfig):
        self.config = config.validate()
        if len(config.vehicles) > 1:
            self.env = MixedEnv(config.vehicles, agent_period_steps=config.agent_period_steps,
                                num_beams=config.num_beams,
                                scan_history=config.scan_history, sensor_model=config.sensor_model,
                                scan_memory=config.scan_memory)
        else:
            self.env = VecEnv.make(config.vehicle, agent_period_steps=config.agent_period_steps,
                                   num_beams=config.num_beams,
                                   builtins=list(config.scenarios) or None, scan_history=config.scan_history,
                                   sensor_model=config.sensor_model, scan_memory=config.scan_memory)
        params = self.env.make_params(ask_always=1.0 if config.ask_always else 0.0,
                                      max_control_steps=config.max_control_steps,
                                      generator_prob=float(config.generator_prob),
                                      dynamics_spread=float(config.dynamics_spread) or None,
                                      goal_replaces_shaping=1.0 if config.goal_replaces_shaping else 0.0,
                                      proximity_penalty=float(config.proximity_penalty),
                                      proximity_margin=float(config.proximity_margin))
        if isinstance(self.env, MixedEnv):
            self.env_params = tuple(with_release(with_sensor_model(with_moving_obstacles(p, config), config), config)
                                    for p in params)
        else:
            self.env_params = with_release(with_sensor_model(with_moving_obstacles(params, config), config), config)
        self.network = make_network(config)
        self.optimizer = make_optimizer(config)
        self.obs_size = self.env.observation_size
        self.init_params = initial_params(config.init_policy, self.network, self.obs_size) if config.init_policy \
            else None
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
        # Two threads share XLA:CPU's cores; one program over several devices (or a GPU's
        # stream) has no idle core to fill. The segment divides the chunk, and the state's
        # layout follows the config alone (checkpoints restore on any device count): run in
        # step, its Inflight stays as it is.
        self.segment = math.gcd(config.overlap, config.iterations_per_chunk) if config.overlap else 0
        self.overlap = self.segment if self.mesh is None and devices[0].platform == "cpu" else 0
        if self.overlap:
            self._actor_segment = jax.jit(self._actor_segment_impl, donate_argnums=1)
            self._learner_segment = jax.jit(self._learner_segment_impl, donate_argnums=1)
            self._learner_thread = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="jaxnav-learner")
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

    ENV_FIELDS = ("env_state", "obs", "episodes", "pending", "chains")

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
        env_state, obs, episodes, pending, chains = self._env_sharded((state.env_state, state.obs, state.episodes,
                                                                        state.pending, state.chains))
        return state.replace(env_state=env_state, obs=obs, episodes=episodes, pending=pending, chains=chains)

    # ------------------------------------------------------------------ init

    def seed_keys(self, key):
        """(num_seeds,) keys: seed s uses fold_in(key, s), so seeds differ in network init and exploration."""
        return jax.vmap(lambda s: jax.random.fold_in(key, s))(jnp.arange(self.config.num_seeds))

    def _init_one(self, key) -> TrainState:
        k_net, k_env, k_loop = jax.random.split(key, 3)
        dummy = jnp.zeros((1, self.obs_size), jnp.float32)
        params = self.network.init(k_net, dummy) if self.init_params is None else jax.tree.map(jnp.asarray,
                                                                                                 self.init_params)
        obs, env_state = self.env.batch_reset(k_env, self.config.num_envs, self.env_params)
        item = {"obs": obs[0], "action": jnp.int32(0), "reward": jnp.float32(0.0), "next_obs": obs[0],
                "discount": jnp.float32(0.0)}
        n = self.config.num_envs
        pending = Pending(obs=jnp.zeros_like(obs), action=jnp.zeros(n, jnp.int32), ret=jnp.zeros(n, jnp.float32),
                          discount=jnp.ones(n, jnp.float32), valid=jnp.zeros(n, bool))
        return TrainState(params=params, target_params=params, opt_state=self.optimizer.init(params),
                          buffer=R.init(item, self.buffer_capacity), env_state=env_state, obs=obs,
                          episodes=jnp.zeros(self.config.num_envs, jnp.int32), pending=pending, key=k_loop,
                          env_steps=jnp.int32(0), updates=jnp.int32(0),
                          chains=empty_chains(n, self.config.n_step, self.obs_size) if self.config.n_step > 1 else None,
                          inflight=self._empty_inflight(obs) if self.segment else None,
                          hazard=R.init(item, self.config.hazard_buffer_size) if self.config.hazard_fraction else None)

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

    def minibatches(self, buffer: R.Replay, keys, hazard: R.Replay | None = None) -> dict:
        """One minibatch per key (U,): field -> (U, batch, ...), uniform over ``buffer``;
        with ``hazard`` its first round(hazard_fraction x batch) rows from that replay
        instead, where it holds any."""
        c = self.config
        batches = jax.vmap(lambda k: R.sample(buffer, k, c.batch_size))(keys)
        if hazard is None:
            return batches
        take = max(1, round(c.hazard_fraction * c.batch_size))
        # A key of its own (folded from the minibatch's): the uniform rows stay the ones
        # drawn without the collision replay.
        drawn = jax.vmap(lambda k: R.sample(hazard, jax.random.fold_in(k, 1), take))(keys)
        return {k: v.at[:, :take].set(jnp.where(hazard.size > 0, drawn[k], v[:, :take])) for k, v in batches.items()}

    def learn(self, buffer: R.Replay, learner, key, enabled=True, hazard: R.Replay | None = None):
        """``updates_per_iteration`` gradient steps on uniform minibatches of ``buffer``;
        learner = (params, target_params, opt_state, updates), kept as is where not
        ``enabled``; with ``hazard`` (the collision replay) the first
        round(hazard_fraction x batch) rows of each minibatch are drawn from it instead,
        once it holds any. -> (new learner, losses (updates_per_iteration,))."""
        c = self.config
        keys = jax.vmap(jax.random.split)(jax.random.split(key, c.updates_per_iteration))
        # Every minibatch is gathered before the first gradient step (the same rows as
        # sampling inside the loop: the buffer does not change during it): one gather of
        # updates x batch rows outside the loop made a 256-env chunk 17 % faster (346k ->
        # 405k control-steps/s, benchmarks/train_throughput.py) with bit-identical weights.
        batches = self.minibatches(buffer, keys[:, 0], hazard)

        def update(carry, xs):
            batch, k_drop = xs
            new, loss = sgd_step(self.network, self.optimizer, c, carry, batch, k_drop)
            return jax.tree.map(lambda a, b: jnp.where(enabled, b, a), carry, new), loss

        return jax.lax.scan(update, learner, (batches, keys[:, 1]))

    def _act_iteration(self, state: TrainState):
        """The actors' half of an iteration: one decision of every env and the transitions it
        closes. -> (state with its env fields, key and env_steps advanced, Inflight, metrics)."""
        c = self.config
        key, k_explore, k_random, k_step, k_update = jax.random.split(state.key, 5)
        q, eps, actions = self.act(state, k_explore, k_random)
        obs, env_state, reward, terminated, truncated, info = self.env.batch_step(
            k_step, state.env_state, actions, self.env_params, self.num_resets, axis_names=(SEED_AXIS,))
        done = info["done"]
        decided = info["agent_active"] if c.transitions == "agent" else jnp.ones_like(done)
        rows, valid, pending = agent_transitions(state.pending, state.obs, actions, reward, info["final_obs"],
                                                 terminated, done, decided, c.gamma)
        chains = state.chains
        if c.n_step > 1:
            # agent_transitions' rows: the N closed at a decision, then the N closed by an episode end.
            n = c.num_envs
            first, second = (jax.tree.map(lambda x, part=part: x[part * n:(part + 1) * n], rows) for part in (0, 1))
            rows1, valid1, chains = chain_transitions(chains, first, valid[:n], jnp.zeros_like(done))
            rows2, valid2, chains = chain_transitions(chains, second, valid[n:], done)
            rows = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), rows1, rows2)
            valid = jnp.concatenate([valid1, valid2])
        env_steps = state.env_steps + c.num_envs
        episode = info["episode"]
        success = episode.completed & ~episode.collided
        metrics = {
            "episodes": jnp.sum(done), "return_sum": jnp.sum(jnp.where(done, episode.ret, 0.0)),
            "successes": jnp.sum(done & success), "collisions": jnp.sum(done & episode.collided),
            "waypoints": jnp.sum(jnp.where(done, episode.waypoints, 0)),
            "length_sum": jnp.sum(jnp.where(done, episode.length, 0)),
            "max_q": jnp.mean(jnp.max(q, axis=1)), "epsilon": jnp.mean(eps),
        }
        handed = Inflight(rows=rows, valid=valid, any_done=jnp.any(done), env_steps=env_steps, key=k_update)
        new_state = state.replace(env_state=env_state, obs=obs, episodes=state.episodes + done.astype(jnp.int32),
                                  pending=pending, key=key, env_steps=env_steps, chains=chains)
        return new_state, handed, metrics

    def _learn_iteration(self, state: TrainState, handed: Inflight):
        """The learner's half: the transitions into the replay, then the gradient steps.
        -> (state with its learner fields and buffer advanced, metrics)."""
        c = self.config
        buffer = R.add_masked(state.buffer, handed.rows, handed.valid)
        hazard = state.hazard
        if hazard is not None:
            # A transition (or n-step chain) ends in a collision where it is terminal and its
            # return negative: completing the mission is its only other terminal, and pays.
            collided = handed.valid & (handed.rows["discount"] == 0.0) & (handed.rows["reward"] < 0.0)
            hazard = R.add_masked(hazard, handed.rows, collided)
        learn = (handed.env_steps >= max(c.learning_starts, c.batch_size)) & (buffer.size >= c.batch_size)
        (params, target_params, opt_state, updates), losses = self.learn(
            buffer, (state.params, state.target_params, state.opt_state, state.updates), handed.key, learn, hazard)
        if c.target_sync == "episode":
            # ROBOTIS copies its one env's target at each episode end. Here any env's end
            # copies it: with N envs ending episodes N times as often and N gradient steps
            # per iteration (the paper preset's replay ratio), a copy still comes about
            # once per episode length of gradient steps, as there.
            sync = learn & handed.any_done
            target_params = jax.tree.map(lambda t, p: jnp.where(sync, p, t), target_params, params)
        metrics = {"loss": jnp.where(learn, jnp.mean(losses), 0.0),
                   "updates_done": learn.astype(jnp.int32) * c.updates_per_iteration}
        return state.replace(params=params, target_params=target_params, opt_state=opt_state, buffer=buffer,
                             updates=updates, hazard=hazard), metrics

    def _iteration(self, state: TrainState):
        state, handed, metrics = self._act_iteration(state)
        state, learned = self._learn_iteration(state, handed)
        return state, {**metrics, **learned}

    def _chunk_impl(self, state: TrainState):
        def body(s, _):
            s, m = jax.vmap(self._iteration, axis_name=SEED_AXIS)(s)
            return self._constrain(s), m

        state, per_iteration = jax.lax.scan(body, self._constrain(state), None, self.config.iterations_per_chunk)
        return state, _chunk_summary(per_iteration)

    # ------------------------------------------------------------------ overlap

    # With ``self.overlap`` K a chunk is I / K segments of K iterations, each two programs run
    # side by side: the actors on the weights the segment starts with, the learner on the
    # transitions of the segment before.
    ACTOR_FIELDS = ("env_state", "obs", "episodes", "pending", "key", "env_steps", "chains")
    LEARNER_FIELDS = ("target_params", "opt_state", "buffer", "updates", "hazard")

    def _empty_inflight(self, obs):
        """Inflight of a segment with no transitions (per seed, leading axis = iteration), so
        that the first segment's learner has nothing to learn from."""
        c = self.config
        rows = 2 * c.num_envs * c.n_step  # agent_transitions' 2N rows, each chain's n_step
        zeros = lambda shape, dtype: jnp.zeros((self.segment,) + shape, dtype)  # noqa: E731
        d = obs.shape[-1]
        return Inflight(rows={"obs": zeros((rows, d), jnp.float32), "action": zeros((rows,), jnp.int32),
                              "reward": zeros((rows,), jnp.float32), "next_obs": zeros((rows, d), jnp.float32),
                              "discount": zeros((rows,), jnp.float32)},
                        valid=zeros((rows,), bool), any_done=zeros((), bool), env_steps=zeros((), jnp.int32),
                        # Learning is off on them (env_steps 0): these keys draw minibatches whose
                        # steps are discarded, so they need not be the seed's (whose stream then
                        # stays the sequential trainer's, step for step).
                        key=jax.random.split(jax.random.PRNGKey(0), self.segment))

    def _actor_segment_impl(self, params, part: TrainState):
        """part: the state's actor fields (the rest None) -> (them K iterations on, Inflight
        with leading axes (seed, iteration), per-iteration metrics (iteration, seed))."""
        def body(s, _):
            s, handed, m = jax.vmap(self._act_iteration, axis_name=SEED_AXIS)(s)
            return s, (handed, m)

        part, (handed, per_iteration) = jax.lax.scan(body, part.replace(params=params), None, self.overlap)
        return part.replace(params=None), jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), handed), per_iteration

    def _learner_segment_impl(self, params, part: TrainState, inflight: Inflight):
        """part: the state's learner fields (the rest None); inflight (seed, iteration, ...)
        -> (them K iterations on, per-iteration metrics (iteration, seed))."""
        def one_seed(s, handed):
            return jax.lax.scan(self._learn_iteration, s, handed)

        part, per_seed = jax.vmap(one_seed)(part.replace(params=params), inflight)
        return part, jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), per_seed)

    @classmethod
    def split_state(cls, state: TrainState) -> tuple:
        """-> (actor part, learner part): copies of ``state`` holding only the actors' or the
        learner's fields (the rest None, the weights and the in-flight segment included),
        the arguments of the two segment programs."""
        empty = {f: None for f in cls.ACTOR_FIELDS + cls.LEARNER_FIELDS + ("params", "inflight")}
        return tuple(state.replace(**{**empty, **{f: getattr(state, f) for f in fields}})
                     for fields in (cls.ACTOR_FIELDS, cls.LEARNER_FIELDS))

    def _run_overlapped(self, state: TrainState):
        segments = []
        for _ in range(self.config.iterations_per_chunk // self.overlap):
            actor_part, learner_part = self.split_state(state)
            # XLA:CPU runs one caller's programs one after the other; from two threads they
            # share the cores. Neither donates the weights both read.
            learned = self._learner_thread.submit(
                lambda p=learner_part, s=state: jax.block_until_ready(self._learner_segment(s.params, p, s.inflight)))
            actor_part, inflight, acted = jax.block_until_ready(self._actor_segment(state.params, actor_part))
            learner_part, learned = learned.result()
            state = learner_part.replace(inflight=inflight, **{f: getattr(actor_part, f) for f in self.ACTOR_FIELDS})
            segments.append({**acted, **learned})
        per_iteration = jax.tree.map(lambda *xs: jnp.concatenate(xs), *segments)
        return state, _chunk_summary(per_iteration)

    def run_chunk(self, state: TrainState):
        """One chunk (``iterations_per_chunk`` iterations of every seed). The input state is
        donated: do not reuse it."""
        if self.overlap:
            return self._run_overlapped(state)
        return self._chunk(state)


def _chunk_summary(per_iteration: dict) -> dict:
    """Per-iteration metrics (iteration, seed) -> the chunk's, per seed."""
    summed = {k: per_iteration[k].sum(0) for k in ("episodes", "return_sum", "successes", "collisions",
                                                    "waypoints", "length_sum", "updates_done")}
    learned = jnp.maximum((per_iteration["loss"] != 0).sum(0), 1)
    summed["loss"] = per_iteration["loss"].sum(0) / learned
    summed["max_q"] = per_iteration["max_q"].mean(0)
    summed["epsilon"] = per_iteration["epsilon"][-1]
    return summed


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

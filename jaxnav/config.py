"""``TrainConfig``: every number of a training run, and the named presets.

Imports no JAX, so ``python -m jaxnav.train --help`` can list every field with its
default and help text (``field_help``) without loading the accelerator stack. A frozen
dataclass: ``dataclasses.replace`` (or ``preset(name, **overrides)``) makes a modified
copy, ``validate`` names every bad field at once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os

from . import AGENT_BEAMS, DEFAULT_VEHICLE, VEHICLES

LOSSES = ("huber", "mse")
OPTIMIZERS = ("adam", "rmsprop")
EPSILON_SCHEDULES = ("linear", "per_episode")
LR_SCHEDULES = ("constant", "linear")
TRANSITIONS = ("agent", "decision")
TARGET_SYNCS = ("updates", "episode")
SELECTIONS = ("xte", "latest")
# Training domains: the scenario domains, and "both": the batch split between the
# ground robot and the WAM-V (vec.MixedEnv).
TRAIN_DOMAINS = ("agv", "asv", "both")
VEHICLES_BY_DOMAIN = {"agv": ("agv",), "asv": ("wamv", "otter", "bream"),
                      "both": (f"{DEFAULT_VEHICLE['agv']}+{DEFAULT_VEHICLE['asv']}",)}


CONFIG_FILE = "config.json"


class RunError(ValueError):
    """A run folder or command line that cannot be used; the message names the problem."""


def _field(default, help: str):  # noqa: A002 - argparse's name for it
    return dataclasses.field(default=default, metadata={"help": help})


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Every number of a run. Each field's ``metadata["help"]`` is its documentation
    (the README's tuning history says why the defaults are what they are)."""

    domain: str = _field("agv", "agv (ground robot), asv (a vessel) or both (half the envs each, one agent)")
    vehicle: str = _field("agv", "vehicle preset trained on: agv | wamv | otter | bream | agv+wamv")
    # 512: the same decisions in half the iterations of 256, faster and as competent.
    num_envs: int = _field(512, "parallel environments per seed")
    total_steps: int = _field(1_536_000, "agent decisions summed over the envs, per seed")
    num_seeds: int = _field(1, "independent agents trained side by side (vmapped)")
    seed: int = _field(0, "PRNG seed: the same seed reproduces the run exactly")
    # network
    hidden: tuple = _field((64, 64), "widths of the Q-network's ReLU hidden layers")
    dropout: float = _field(0.0, "dropout after the last hidden layer (training only)")
    dueling: bool = _field(False, "dueling head (V + A - mean A) instead of a linear one")
    double: bool = _field(True, "double DQN target (online argmax, target value)")
    init_policy: str = _field("", "policy file whose weights start the networks (fine-tuning; a shorter history is zero-padded)")
    # optimisation
    loss: str = _field("huber", "TD loss: huber | mse")
    optimizer: str = _field("adam", "adam | rmsprop")
    learning_rate: float = _field(3e-4, "initial learning rate")
    rmsprop_decay: float = _field(0.9, "RMSprop's rho")
    # A constant rate let the greedy policy degrade late in the default run.
    lr_schedule: str = _field("linear", "constant, or linear decay to lr_end_fraction x learning_rate")
    lr_end_fraction: float = _field(0.1, "final learning rate as a share of the initial one (linear schedule)")
    max_grad_norm: float = _field(10.0, "global gradient-norm clip")
    gamma: float = _field(0.99, "discount per agent decision")
    n_step: int = _field(1, "agent transitions chained into one TD target (n-step returns; 1: one-step DQN)")
    batch_size: int = _field(256, "transitions per gradient step")
    # A third of the default run's transitions: a 131k buffer peaked early and degraded.
    buffer_size: int = _field(1_048_576, "replay capacity in transitions (rounded to a multiple of num_envs)")
    learning_starts: int = _field(10_000, "decisions collected before the first gradient step")
    hazard_fraction: float = _field(0.0, "share of each minibatch drawn from a replay of the transitions ending in a collision (0: off)")
    hazard_buffer_size: int = _field(65_536, "capacity of that collision replay, in transitions")
    updates_per_iteration: int = _field(4, "gradient steps per decision of every env (replay ratio x num_envs / batch)")
    target_update_every: int = _field(250, "gradient steps between target-network updates (target_sync 'updates')")
    target_sync: str = _field("updates", "updates: every target_update_every steps | episode: a copy at any env's episode end")
    online_bootstrap_steps: int = _field(0, "first gradient steps whose TD target uses the online network (ROBOTIS: 2,000)")
    tau: float = _field(1.0, "1: hard target copy; < 1: Polyak averaging at each target update")
    goal_replaces_shaping: bool = _field(False, "a decision reaching a waypoint earns the goal reward alone (Eq. 1 as printed)")
    proximity_penalty: float = _field(0.0, "near misses: a decision whose closest gap g < margin earns -penalty (1 - g / margin) too; 0: Eq. 1-3 alone")
    proximity_margin: float = _field(1.0, "footprint radii of gap (footprint to obstacle) below which proximity_penalty starts")
    # exploration
    epsilon_schedule: str = _field("linear", "linear (over epsilon_fraction of the run) | per_episode (x decay)")
    epsilon_start: float = _field(1.0, "initial exploration rate")
    epsilon_end: float = _field(0.05, "final exploration rate")
    epsilon_fraction: float = _field(0.3, "linear: share of total_steps to reach epsilon_end")
    epsilon_decay: float = _field(0.99, "per_episode: epsilon x= decay at each episode end of an env")
    # environment
    # Consulting the agent only while the gate is open, as on the vehicle, trained better.
    ask_always: bool = _field(False, "the agent commands at every decision, not only while Algorithm 1's gate is open")
    transitions: str = _field("agent", "agent: semi-MDP transitions between agent decisions | decision: every decision")
    agent_period_steps: int = _field(5, "control steps (0.1 s) per agent decision: 5 = 2 Hz")
    max_control_steps: int = _field(3000, "training episode limit in control steps (the paper used 6,000)")
    scenarios: tuple = _field((), "fixed layouts mixed into resets (built-in names or JSON paths); () = the domain's built-ins")
    scan_history: int = _field(0, "previous decisions' scans appended to Eq. 6's observation (0: the paper's; motion needs >= 1)")
    num_beams: int = _field(AGENT_BEAMS, "LiDAR sectors of Eq. 6 the agent observes (the paper's 24; its policy file records them)")
    drifting_prob: float | None = _field(None, "share of procedural circles drifting in a random direction (null: the generator's, 0 ground, 0.1 vessels)")
    encounter_prob: float = _field(0.0, "share of procedural obstacles timed to cross, meet head-on or be overtaken on their leg (a third each)")
    obstacle_speed_fraction: float = _field(0.4, "speed of moving obstacles as a share of the vehicle's cruise speed")
    generator_prob: float = _field(0.75, "share of resets drawing a procedural layout instead of a fixed one")
    scan_memory: int | None = _field(None, "agent ticks of returns the scan keeps (null: the vehicle preset's, 2 vessels, 0 ground)")
    closing_release: bool = _field(False, "train with Algorithm 1's longer release for closing obstacles (evaluation and the vehicle always use the preset's)")
    dynamics_spread: float = _field(0.0, "the vehicle's mass, damping and thrust each scaled by U(1-s, 1+s) per fresh layout (0: the model's)")
    # The boat's sensors (NavEnv(sensor_model=True)) and what they look like to the agent.
    sensor_model: bool = _field(False, "train with the boat's sensors: pitched LiDAR (vessels), water rejection, the noise fields below")
    gps_noise: float = _field(0.0, "sensor_model: GPS sigma per axis per decision, share of the LiDAR range (1 m of 15 m: 0.067)")
    compass_noise_deg: float = _field(0.0, "sensor_model: compass sigma per decision, degrees")
    obstacle_flicker: float = _field(0.0, "sensor_model: probability an obstacle is missing from a decision's scan")
    short_sight_prob: float = _field(0.0, "sensor_model: probability a decision's scan reaches only U(0.2, 1) of the range")
    spurious_echo_prob: float = _field(0.0, "sensor_model: per-beam probability of a spurious echo at U(0.3, 1) of the range")
    max_pitch_deg: float = _field(0.0, "sensor_model, vessels: random sea, pitch amplitude up to this (2.5 s period)")
    max_roll_deg: float = _field(0.0, "sensor_model, vessels: random sea, roll amplitude up to this")
    low_obstacle_prob: float = _field(0.0, "sensor_model: share of procedural circles 0.35 m high (a pitched scan may pass over)")
    # A reset costs about a decision; 1/16 still exceeds the envs that finish per decision.
    reset_fraction: float = _field(0.0625, "fresh layouts drawn per decision as a share of num_envs (optimistic resets)")
    # loop
    # In step, the two halves of an iteration leave a core of XLA:CPU mostly idle; side by
    # side a default chunk took 0.65x the time, six seeds learned alike (README, "Trainer speed").
    overlap: int = _field(20, "K: actors and learner side by side on one CPU device, the learner K iterations behind; 0: in step")
    iterations_per_chunk: int = _field(100, "decisions of every env per jitted chunk (one log line, one progress tick)")
    checkpoint_every: int = _field(250_000, "decisions between checkpoints (fired when a chunk crosses the boundary)")
    keep_checkpoints: int = _field(3, "checkpoints kept in the run folder")
    # With none colliding, the Wilson 95 % upper bound on the collision rate is 3.7 % at 100.
    eval_episodes: int = _field(100, "randomised episodes per built-in mission in eval.json (0: no evaluation)")
    validate_every: int = _field(2, "chunks between validations on procedural layouts (0: off, export the last)")
    # 256, not 32: 32 layouts (success 1.0 at most checkpoints) let selection pick a checkpoint
    # that collided on 3.5 % of the suite's static layouts (seed 0); 256 picked ones at 0 % for
    # seeds 0-2 (README, "Today's default run").
    validation_layouts: int = _field(256, "procedural layouts of each validation (the same every time)")
    # latest, not xte: over seeds 0-2 the XTE tie-break picked checkpoints that hit the WAM-V's
    # small buoys in 228 / 28 / 653 of 1,000 missions, latest 1 / 28 / 548 (README, "Model selection").
    selection: str = _field("latest", "policy.npz: latest, the latest validation within a layout of the best success | xte: the best, lowest XTE")
    # A ground-trained agent's checkpoints differ most on the water (the WAM-V's small buoys:
    # 1-357 of 1,000 within one run), which ground layouts do not show (README, "Validating on the water").
    validation_vehicles: tuple = _field((), "vehicles model selection validates on, each on its own layouts "
                                            "(empty: those trained on; [\"agv\", \"wamv\"]: water too)")
    devices: int = _field(0, "devices the env batch is split over (0: all, of every process under jax.distributed)")

    @property
    def vehicles(self) -> tuple:
        """The vehicle presets trained on: ('agv',) or, for domain 'both', ('agv', 'wamv')."""
        return tuple(str(self.vehicle).split("+"))

    def validate(self) -> "TrainConfig":
        problems = []
        if self.domain not in TRAIN_DOMAINS:
            problems.append(f"domain {self.domain!r} is not one of {TRAIN_DOMAINS}")
        elif self.vehicle not in VEHICLES_BY_DOMAIN[self.domain]:
            problems.append(f"vehicle {self.vehicle!r} is not a {self.domain} vehicle "
                            f"({', '.join(VEHICLES_BY_DOMAIN[self.domain])})")
        for name in ("num_envs", "total_steps", "num_seeds", "batch_size", "buffer_size", "iterations_per_chunk",
                     "updates_per_iteration", "target_update_every", "agent_period_steps", "max_control_steps",
                     "checkpoint_every", "keep_checkpoints", "n_step", "hazard_buffer_size", "num_beams"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                problems.append(f"{name} must be a positive integer, got {value!r}")
        for name in ("scan_history", "online_bootstrap_steps", "learning_starts", "eval_episodes", "devices", "seed", "validate_every", "validation_layouts"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                problems.append(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("dueling", "double", "ask_always", "goal_replaces_shaping", "sensor_model",
                     "closing_release"):
            if not isinstance(getattr(self, name), bool):
                problems.append(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not isinstance(self.overlap, int) or isinstance(self.overlap, bool) or self.overlap < 0:
            problems.append(f"overlap must be a non-negative integer, got {self.overlap!r}")
        if not isinstance(self.init_policy, str):
            problems.append(f"init_policy must be a policy file path or '', got {self.init_policy!r}")
        if not self.hidden or any(not isinstance(w, int) or w < 1 for w in self.hidden):
            problems.append(f"hidden must be a non-empty tuple of positive layer widths, got {self.hidden!r}")
        checks = [("loss", LOSSES), ("optimizer", OPTIMIZERS), ("epsilon_schedule", EPSILON_SCHEDULES),
                  ("lr_schedule", LR_SCHEDULES), ("transitions", TRANSITIONS), ("target_sync", TARGET_SYNCS),
                  ("selection", SELECTIONS)]
        for name, allowed in checks:
            if getattr(self, name) not in allowed:
                problems.append(f"{name} {getattr(self, name)!r} is not one of {allowed}")
        sensor_fields = [("gps_noise", 0.0, 1.0), ("compass_noise_deg", 0.0, 45.0), ("obstacle_flicker", 0.0, 1.0),
                         ("short_sight_prob", 0.0, 1.0), ("spurious_echo_prob", 0.0, 1.0),
                         ("max_pitch_deg", 0.0, 30.0), ("max_roll_deg", 0.0, 30.0), ("low_obstacle_prob", 0.0, 1.0)]
        asked = [name for name, _, _ in sensor_fields
                 if isinstance(getattr(self, name), (int, float)) and getattr(self, name) != 0]
        if asked and self.sensor_model is not True:
            problems.append(f"{', '.join(asked)} need sensor_model true")
        ranges = sensor_fields + [("dropout", 0.0, 0.95), ("generator_prob", 0.0, 1.0), ("dynamics_spread", 0.0, 0.5),
                  ("encounter_prob", 0.0, 1.0), ("obstacle_speed_fraction", 0.0, 0.9), ("reset_fraction", 1e-9, 1.0),
                  ("gamma", 0.0, 1.0), ("tau", 1e-6, 1.0), ("epsilon_start", 0.0, 1.0),
                  ("epsilon_end", 0.0, 1.0), ("epsilon_fraction", 1e-9, 1.0), ("epsilon_decay", 0.0, 1.0),
                  ("rmsprop_decay", 0.0, 1.0), ("lr_end_fraction", 0.0, 1.0), ("hazard_fraction", 0.0, 0.9),
                  ("proximity_penalty", 0.0, 1000.0), ("proximity_margin", 1e-3, 100.0)]
        for name, lo, hi in ranges:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not (lo <= value <= hi) or not math.isfinite(value):
                problems.append(f"{name} must be in [{lo}, {hi}], got {value!r}")
        if self.scan_memory is not None and (not isinstance(self.scan_memory, int) or isinstance(self.scan_memory, bool)
                                             or self.scan_memory < 0):
            problems.append(f"scan_memory must be null or a non-negative integer, got {self.scan_memory!r}")
        if self.drifting_prob is not None and (not isinstance(self.drifting_prob, (int, float))
                                               or not 0.0 <= self.drifting_prob <= 1.0):
            problems.append(f"drifting_prob must be null or in [0.0, 1.0], got {self.drifting_prob!r}")
        if len(self.vehicles) > 1 and isinstance(self.num_envs, int) and self.num_envs % len(self.vehicles):
            problems.append(f"num_envs {self.num_envs} must be divisible by the {len(self.vehicles)} vehicles "
                            f"of {self.vehicle!r}")
        if not isinstance(self.validation_vehicles, tuple) or any(v not in VEHICLES for v in self.validation_vehicles):
            problems.append(f"validation_vehicles must be a list of vehicles ({', '.join(VEHICLES)}), "
                            f"got {self.validation_vehicles!r}")
        if len(self.vehicles) > 1 and self.scenarios:
            problems.append("scenarios cannot be given for domain 'both' (each vehicle trains on its own built-ins)")
        for name in ("learning_rate", "max_grad_norm"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                problems.append(f"{name} must be a positive number, got {value!r}")
        if not problems:
            chunk = self.num_envs * self.iterations_per_chunk
            if self.total_steps % chunk:
                problems.append(f"total_steps {self.total_steps} is not a whole number of chunks (num_envs "
                                f"{self.num_envs} x iterations_per_chunk {self.iterations_per_chunk} = {chunk} "
                                f"decisions); give a multiple of {chunk} or a smaller iterations_per_chunk")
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
        for name in ("hidden", "scenarios", "validation_vehicles"):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data).validate()

    def digest(self) -> str:
        """SHA-256 of the canonical JSON: names a config in exports and checkpoints."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()


def field_help() -> dict:
    """{field name: (default, help text)} in declaration order, for the CLI."""
    return {f.name: (f.default, f.metadata.get("help", "")) for f in dataclasses.fields(TrainConfig)}


TRAIN_PRESETS = {
    # What learns fastest on this machine (benchmarks/time_to_competence.py).
    "fast": TrainConfig(),
    # Fewer collisions with moving obstacles, at a wider berth everywhere (README, "The
    # robust preset"): five-step returns, one past scan in the observation, six in ten
    # procedural obstacles timed to cross, meet or be overtaken, two in ten circles drifting.
    # 72 sectors since session 24: the 24-beam recipe's water figures hung on the seed.
    "robust": TrainConfig(n_step=5, scan_history=1, encounter_prob=0.6, drifting_prob=0.2, num_beams=72),
    # The paper / ROBOTIS TurtleBot3 DQN: 3 ReLU layers of 64, dropout 0.2, linear head,
    # RMSprop 2.5e-4 rho 0.9, batch 64, MSE, hard target copy every 2,000 updates,
    # epsilon 1.0 x0.99 per episode to 0.05, episodes of 6,000 control steps.
    # ROBOTIS's regime (DESIGN.md): the target copied at episode ends (any env's: see
    # dqn's target_sync), the online network bootstrapping itself for the first 2,000
    # gradient steps, one gradient step of 64 per transition (16 envs, 16 steps per
    # iteration: ROBOTIS's replay ratio), the goal reward replacing the shaping term, the
    # learner in step with the actor.
    "paper": TrainConfig(hidden=(64, 64, 64), dropout=0.2, double=False, loss="mse", optimizer="rmsprop",
                         learning_rate=2.5e-4, lr_schedule="constant", batch_size=64, num_envs=16,
                         updates_per_iteration=16, total_steps=480_000, target_sync="episode",
                         online_bootstrap_steps=2000, goal_replaces_shaping=True,
                         epsilon_schedule="per_episode", max_control_steps=6000, learning_starts=64,
                         overlap=0),
}


def preset(name: str, **overrides) -> TrainConfig:
    """A named preset with ``overrides`` applied, validated."""
    if name not in TRAIN_PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(TRAIN_PRESETS)}")
    return dataclasses.replace(TRAIN_PRESETS[name], **overrides).validate()


def load_run_config(run_dir: str) -> TrainConfig:
    """The config a run folder was trained with (its config.json); RunError otherwise."""
    path = os.path.join(run_dir, CONFIG_FILE)
    if not os.path.isfile(path):
        raise RunError(f"{run_dir}: not a run folder (no {CONFIG_FILE})")
    try:
        with open(path) as f:
            return TrainConfig.from_json(json.load(f))
    except (json.JSONDecodeError, TypeError, ValueError) as err:
        raise RunError(f"{path}: unreadable config ({err})") from None

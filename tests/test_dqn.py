"""The learning machinery: network parity with the NumPy forward pass, a probe MDP with
known Q-values, seed independence, the learning-rate schedule, semi-MDP transitions and
a tiny end-to-end training run that learns a trivial mission."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import qnet
from jaxnav.config import preset
from jaxnav.dqn import QNetwork, Trainer, make_network, make_optimizer, make_train, sgd_step
from jaxnav.evaluator import Evaluator
from jaxnav.scenarios import load_scenario
from jaxnav.runs import policy_weights

DATA = os.path.join(os.path.dirname(__file__), "data")
TURN_RIGHT = os.path.join(DATA, "agv_turn_right.json")


@pytest.mark.parametrize("dueling", [False, True])
def test_flax_network_equals_the_numpy_forward_pass(dueling):
    net = QNetwork(hidden=(64, 64, 64), dropout=0.2, dueling=dueling)
    params = net.init(jax.random.key(3), jnp.zeros((1, 28)))
    obs = jax.random.uniform(jax.random.key(4), (10_000, 28))
    expected = np.asarray(net.apply(params, obs))  # deterministic: dropout off
    weights = {k: np.asarray(v) for k, v in qnet.flatten_flax_params(params).items()}
    got = qnet.q_values(weights, np.asarray(obs))
    np.testing.assert_allclose(got, expected, atol=1e-5)
    np.testing.assert_array_equal(got.argmax(-1), expected.argmax(-1))


def _probe_batch():
    # s0 -> s1 for every action (reward 0, not terminal); s1 terminal, reward 1 only for
    # action 2; s2 -> s1 cut by a time limit (terminated 0): it must still bootstrap.
    eye = np.eye(28, dtype=np.float32)
    s0, s1, s2 = eye[0], eye[1], eye[2]
    rows = []
    for a in range(5):
        rows.append((s0, a, 0.0, s1, 0.0))
        rows.append((s1, a, 1.0 if a == 2 else 0.0, s1, 1.0))
        rows.append((s2, a, 0.0, s1, 0.0))
    obs, act, rew, nxt, term = map(np.array, zip(*rows))
    return {"obs": jnp.asarray(obs), "action": jnp.asarray(act, jnp.int32), "reward": jnp.asarray(rew, jnp.float32),
            "next_obs": jnp.asarray(nxt), "discount": jnp.asarray(0.99 * (1.0 - term), jnp.float32)}


@pytest.mark.parametrize("name", ["fast", "paper"])
def test_probe_mdp_learns_the_known_q_values(name):
    config = preset(name, learning_rate=3e-3, optimizer="adam", target_update_every=50, dropout=0.0,
                    target_sync="updates")
    net, opt = make_network(config), make_optimizer(config)
    params = net.init(jax.random.key(0), jnp.zeros((1, 28)))
    batch = _probe_batch()

    @jax.jit
    def fit(carry, key):
        def body(c, k):
            return sgd_step(net, opt, config, c, batch, k)
        return jax.lax.scan(body, carry, jax.random.split(key, 4000))

    (params, _, _, updates), _ = fit((params, params, opt.init(params), jnp.int32(0)), jax.random.key(1))
    assert int(updates) == 4000
    q = np.asarray(net.apply(params, batch["obs"]))
    gamma = config.gamma
    q_s1 = q[1::3]  # rows of s1, actions 0..4
    np.testing.assert_allclose(np.diag(q_s1), [0, 0, 1, 0, 0], atol=0.03)
    np.testing.assert_allclose(np.diag(q[0::3]), gamma, atol=0.03)  # Q(s0, a) = gamma * max Q(s1)
    np.testing.assert_allclose(np.diag(q[2::3]), gamma, atol=0.03)  # truncation bootstraps


TINY = dict(num_envs=32, total_steps=32 * 50 * 6, iterations_per_chunk=50, learning_starts=500, batch_size=64,
            buffer_size=8192, scenarios=(TURN_RIGHT,), generator_prob=0.0, max_control_steps=400,
            epsilon_fraction=0.5, target_update_every=100, eval_episodes=0, learning_rate=1e-3,
            ask_always=True,  # no obstacles: the agent must be asked to act at all
            # The in-step learner; overlap's is the same one segment late (test_overlap_...).
            overlap=0)


@pytest.fixture(scope="module")
def tiny_run():
    config = preset("fast", **TINY)
    train = make_train(config)
    untrained = policy_weights(train.trainer.init(jax.random.PRNGKey(0)))
    state, history = train(jax.random.PRNGKey(0))
    return config, untrained, state, history


def test_tiny_training_learns_a_trivial_mission(tiny_run):
    config, untrained, state, history = tiny_run
    evaluator = Evaluator("agv", 4, agent_always=True)  # the agent drives the whole mission
    scenario = load_scenario(TURN_RIGHT)
    before = evaluator.evaluate(untrained, scenario)["success"]
    after = evaluator.evaluate(policy_weights(state), scenario)["success"]
    assert before < 0.5 and after == 1.0
    late = history[-1]
    assert late["successes"][0] > 0.5 * late["episodes"][0]
    assert int(state.env_steps[0]) == config.total_steps and int(state.updates[0]) > 0


def test_seeds_differ_in_init_and_exploration():
    config = preset("fast", **dict(TINY, num_seeds=2, total_steps=32 * 50))
    train = make_train(config)
    state = train.trainer.init(jax.random.PRNGKey(0))
    k0 = jax.tree.leaves(state.params)
    kernels = [x for x in k0 if x.ndim == 3]  # (seed, in, out); biases start at zero in both
    assert kernels and all(not np.allclose(x[0], x[1]) for x in kernels)
    state, _ = train.trainer.run_chunk(state)
    assert not np.array_equal(np.asarray(state.obs[0]), np.asarray(state.obs[1]))


def test_linear_learning_rate_schedule_decays_to_its_end_fraction():
    import optax

    config = preset("fast", num_envs=4, total_steps=40, iterations_per_chunk=10, updates_per_iteration=2,
                    lr_schedule="linear",
                    lr_end_fraction=0.1, learning_rate=1e-2)
    optimizer = make_optimizer(config)
    params = {"w": jnp.zeros(3)}
    state = optimizer.init(params)
    steps = []
    for _ in range(20):  # 10 iterations x 2 updates: the whole run
        updates, state = optimizer.update({"w": jnp.ones(3)}, state, params)
        params = optax.apply_updates(params, updates)
        steps.append(float(-updates["w"][0]))
    # Adam's step on a constant gradient is the learning rate itself: linear from 1e-2
    # towards 1e-3, reached at the run's 20th gradient step.
    np.testing.assert_allclose(steps, [1e-2 * (1 - 0.9 * k / 20) for k in range(20)], rtol=1e-3)
    with pytest.raises(ValueError, match="lr_schedule"):
        preset("fast", lr_schedule="cosine")


def test_agent_transitions_span_the_decisions_without_the_agent():
    from jaxnav.dqn import Pending, agent_transitions

    g = 0.9
    obs = [np.full((1, 2), float(t), np.float32) for t in range(6)]
    final = np.full((1, 2), 99.0, np.float32)
    # (decided, reward, terminated, done) per decision of one env
    script = [(True, 1.0, False, False), (False, 2.0, False, False), (True, 3.0, False, False),
              (False, 4.0, True, True), (False, 5.0, False, False), (True, 6.0, False, True)]
    pending = Pending(obs=jnp.zeros((1, 2)), action=jnp.zeros(1, jnp.int32), ret=jnp.zeros(1),
                      discount=jnp.ones(1), valid=jnp.zeros(1, bool))
    emitted = []
    for t, (decided, r, term, done) in enumerate(script):
        rows, valid, pending = agent_transitions(pending, jnp.asarray(obs[t]), jnp.array([t]), jnp.array([r]),
                                                 jnp.asarray(final), jnp.array([term]), jnp.array([done]),
                                                 jnp.array([decided]), g)
        for i in np.nonzero(np.asarray(valid))[0]:
            emitted.append((float(rows["obs"][i, 0]), int(rows["action"][i]), float(rows["reward"][i]),
                            float(rows["next_obs"][i, 0]), float(rows["discount"][i])))
    expected = [(0.0, 0, 1.0 + g * 2.0, 2.0, g * g),  # decision 0 -> decision 2 across decision 1
                (2.0, 2, 3.0 + g * 4.0, 99.0, 0.0),  # decision 2 -> termination at 3
                (5.0, 5, 6.0, 99.0, g)]  # decision 5 ends in a truncation: bootstraps
    np.testing.assert_allclose(emitted, expected, rtol=1e-6)


@pytest.mark.parametrize("n_step", [2, 3, 5])
def test_n_step_chains_are_the_discounted_sums_of_consecutive_transitions(n_step):
    from jaxnav.dqn import chain_transitions, empty_chains

    rng = np.random.default_rng(n_step)
    envs, steps = 3, 40
    # Per env a stream of one-step transitions (some steps carry none), episodes ending at random.
    has = rng.random((steps, envs)) < 0.7
    end = (rng.random((steps, envs)) < 0.15) & has  # an episode ends with a transition (agent_transitions' row 2)
    reward = rng.normal(size=(steps, envs)).astype(np.float32)
    discount = np.where(rng.random((steps, envs)) < 0.2, 0.0, rng.uniform(0.8, 0.99, (steps, envs))).astype(np.float32)
    obs_id = np.arange(steps * envs, dtype=np.float32).reshape(steps, envs)

    chains = empty_chains(envs, n_step, 1)
    emitted = []
    for t in range(steps):
        row = {"obs": jnp.asarray(obs_id[t][:, None]), "action": jnp.asarray(np.arange(envs), jnp.int32),
               "reward": jnp.asarray(reward[t]), "next_obs": jnp.asarray(-obs_id[t][:, None]),
               "discount": jnp.asarray(discount[t])}
        rows, valid, chains = chain_transitions(chains, row, jnp.asarray(has[t]), jnp.asarray(end[t]))
        for i in np.flatnonzero(np.asarray(valid)):
            emitted.append((float(rows["obs"][i, 0]), float(rows["next_obs"][i, 0]), float(rows["reward"][i]),
                            float(rows["discount"][i])))

    # Reference: split each env's transitions into episodes, then chain up to n within each.
    expected = []
    for e in range(envs):
        episode = []
        for t in range(steps):
            if has[t, e]:
                episode.append(t)
            if end[t, e] or t == steps - 1:
                for i, start in enumerate(episode):
                    chain = episode[i:i + n_step]
                    if len(chain) < n_step and not end[t, e]:
                        continue  # still open when the stream stops
                    ret, disc = 0.0, 1.0
                    for k in chain:
                        ret, disc = ret + disc * float(reward[k, e]), disc * float(discount[k, e])
                    expected.append((float(obs_id[start, e]), float(-obs_id[chain[-1], e]), ret, disc))
                episode = []
    assert len(emitted) == len(expected) > steps
    np.testing.assert_allclose(sorted(emitted), sorted(expected), rtol=1e-5, atol=1e-6)


def test_moving_obstacles_in_training_follow_the_config_per_vehicle():
    from jaxnav.config import preset
    from jaxnav.dqn import with_moving_obstacles
    from jaxnav.env import NavEnv

    for vehicle, cruise in (("agv", 0.5), ("wamv", 1.5)):
        params = NavEnv(vehicle, builtins=[]).default_params
        assert with_moving_obstacles(params, preset("fast")) is params  # unset: the generator's own
        config = preset("fast", drifting_prob=0.2, encounter_prob=0.3, obstacle_speed_fraction=0.4)
        gen = with_moving_obstacles(params, config).generator
        np.testing.assert_allclose([gen.moving_prob, gen.max_obstacle_speed, gen.crossing_prob, gen.head_on_prob,
                                    gen.overtaking_prob, gen.encounter_speed, gen.vehicle_speed],
                                   [0.2, 0.4 * cruise, 0.1, 0.1, 0.1, 0.4 * cruise, cruise], rtol=1e-6)
        assert gen.min_radius == params.generator.min_radius  # the rest of the layout is the vehicle's


def test_training_runs_without_the_closing_release_unless_asked():
    import math

    from jaxnav.config import preset
    from jaxnav.dqn import with_release
    from jaxnav.env import NavEnv

    params = NavEnv("agv", builtins=[]).default_params
    assert abs(float(params.vehicle.autonomy.closing_speed) - 0.2) < 1e-7  # the preset's, as evaluation runs it
    trained = with_release(params, preset("fast"))
    assert math.isinf(float(trained.vehicle.autonomy.closing_speed))
    assert trained.vehicle.autonomy.release_ticks == params.vehicle.autonomy.release_ticks
    assert with_release(params, preset("fast", closing_release=True)) is params


def test_the_sensor_randomisation_follows_the_config_per_vehicle():
    import math

    from jaxnav.config import preset
    from jaxnav.dqn import with_sensor_model
    from jaxnav.env import NavEnv

    config = preset("fast", sensor_model=True, gps_noise=0.067, compass_noise_deg=2.0, obstacle_flicker=0.3,
                    short_sight_prob=0.2, spurious_echo_prob=0.005, max_pitch_deg=3.0, max_roll_deg=1.5,
                    low_obstacle_prob=0.4)
    for vehicle, max_range in (("agv", 3.0), ("bream", 15.0)):
        params = NavEnv(vehicle, builtins=[]).default_params
        assert with_sensor_model(params, preset("fast")) is params
        p = with_sensor_model(params, config)
        np.testing.assert_allclose(
            [p.gps_noise_std, p.compass_noise_std, p.obstacle_flicker, p.short_sight_prob, p.spurious_echo_prob,
             p.max_pitch_amplitude, p.max_roll_amplitude, p.low_obstacle_prob],
            [0.067 * max_range, math.radians(2.0), 0.3, 0.2, 0.005, math.radians(3.0), math.radians(1.5), 0.4],
            rtol=1e-6)


def test_a_policy_file_starts_the_networks_and_a_shorter_history_is_zero_padded(tmp_path):
    from jaxnav.dqn import initial_params
    from jaxnav.policy_file import PolicyError
    from tests.policies import random_weights, write_policy

    weights = random_weights(width=16, seed=2)
    path = write_policy(tmp_path / "p.npz", weights, hidden=(16,))
    network = QNetwork(hidden=(16,))
    obs = np.random.default_rng(0).uniform(size=(64, 28 + 24)).astype(np.float32)  # history 1
    params = initial_params(path, network, 28 + 24)
    q = np.asarray(network.apply(jax.tree.map(jnp.asarray, params), obs))
    np.testing.assert_allclose(q, qnet.q_values(weights, obs[:, :28], np), atol=1e-5)  # acts as it did
    with pytest.raises(PolicyError, match="do not match this network"):
        initial_params(path, QNetwork(hidden=(16, 16)), 28)
    with pytest.raises(PolicyError, match="hidden_0/kernel is"):
        initial_params(path, network, 20)


def test_robotis_target_regime_online_bootstrap_and_no_periodic_copy_in_episode_mode():
    from jaxnav.dqn import td_loss

    config = preset("paper", dropout=0.0)
    assert (config.target_sync, config.online_bootstrap_steps, config.goal_replaces_shaping) == ("episode", 2000, True)
    assert config.updates_per_iteration * config.batch_size == config.num_envs * 64  # one step of 64 per transition
    net, opt = make_network(config), make_optimizer(config)
    params = net.init(jax.random.key(0), jnp.zeros((1, 28)))
    target = net.init(jax.random.key(1), jnp.zeros((1, 28)))
    batch, key = _probe_batch(), jax.random.key(2)
    online, _ = td_loss(net, config, params, target, batch, key, online_target=True)
    itself, _ = td_loss(net, config, params, params, batch, key)
    with_target, _ = td_loss(net, config, params, target, batch, key)
    assert float(online) == float(itself) != float(with_target)
    # In episode mode the gradient step never copies the target, however many steps pass.
    carry = (params, target, opt.init(params), jnp.int32(config.target_update_every - 1))
    (_, target_after, _, _), _ = sgd_step(net, opt, config, carry, batch, key)
    assert all(bool(jnp.array_equal(a, b)) for a, b in zip(jax.tree.leaves(target_after), jax.tree.leaves(target)))


def test_episode_ends_copy_the_target_network():
    config = preset("paper", num_envs=4, iterations_per_chunk=1, total_steps=24, max_control_steps=10,
                    scenarios=(os.path.join(os.path.dirname(__file__), "data", "agv_turn_right.json"),),
                    buffer_size=64, batch_size=8, updates_per_iteration=2, learning_starts=8, dropout=0.0,
                    reset_fraction=1.0, ask_always=True)
    trainer = Trainer(config)
    state = trainer.init(jax.random.PRNGKey(0))
    same = lambda a, b: all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
    copies = holds = 0
    for _ in range(trainer.num_chunks):
        before = jax.device_get(state.target_params)
        state, m = trainer.run_chunk(state)  # one iteration per chunk
        m, params, target = jax.device_get((m, state.params, state.target_params))
        if m["updates_done"][0] and m["episodes"][0]:
            assert same(target, params)  # an episode ended: the target is the online network
            copies += 1
        elif m["updates_done"][0]:
            assert same(target, before) and not same(target, params)  # no episode ended: held
            holds += 1
    assert copies and holds, (copies, holds)  # episodes of two decisions: both cases occur


def test_overlap_learns_the_sequential_trainers_transitions_one_segment_later():
    # Random actions (epsilon 1) make the transitions independent of the weights. Then the
    # overlapped actors must step the envs exactly as the sequential trainer does, and its
    # learner, taking each segment's transitions one segment late, must reach the
    # sequential learner's weights, optimiser state and replay one segment late.
    settings = dict(num_envs=8, iterations_per_chunk=4, total_steps=8 * 4 * 3, learning_starts=16, batch_size=16,
                    buffer_size=256, updates_per_iteration=2, target_update_every=3, scenarios=(TURN_RIGHT,),
                    generator_prob=0.0, max_control_steps=60, eval_episodes=0, ask_always=True, epsilon_start=1.0,
                    epsilon_end=1.0)
    sequential = Trainer(preset("fast", **dict(settings, overlap=0)))
    overlapped = Trainer(preset("fast", **dict(settings, overlap=4)))  # one segment a chunk
    seq_state, ov_state = sequential.init(jax.random.PRNGKey(3)), overlapped.init(jax.random.PRNGKey(3))
    expected = _learner_of(seq_state)  # after chunk -1: nothing learned
    for _ in range(3):
        seq_state, _ = sequential.run_chunk(seq_state)
        ov_state, ov_metrics = overlapped.run_chunk(ov_state)
        assert_trees_equal(_actors_of(ov_state), _actors_of(seq_state))
        assert_trees_equal(_learner_of(ov_state), expected)
        expected = _learner_of(seq_state)
    assert int(ov_state.updates[0]) > 0 and float(ov_metrics["loss"][0]) > 0.0
    # Segments of 2 in chunks of 4 are segments of 2 in chunks of 2, two chunks at a time.
    greedy = dict(settings, epsilon_start=0.5, epsilon_end=0.5)
    fours, twos = (Trainer(preset("fast", **dict(greedy, overlap=2, iterations_per_chunk=i))) for i in (4, 2))
    a, b = fours.init(jax.random.PRNGKey(4)), twos.init(jax.random.PRNGKey(4))
    for _ in range(2):
        a, _ = fours.run_chunk(a)
        b, _ = twos.run_chunk(twos.run_chunk(b)[0])
    assert_trees_equal((_actors_of(a), _learner_of(a)), (_actors_of(b), _learner_of(b)))
    # The segment divides the chunk: the greatest common divisor of the two.
    assert Trainer(preset("fast", **dict(settings, overlap=6))).overlap == 2
    with pytest.raises(ValueError, match="overlap must be a non-negative integer"):
        preset("fast", overlap=-1)


def _learner_of(state):
    return jax.device_get({f: getattr(state, f) for f in ("params", "target_params", "opt_state", "buffer", "updates")})


def _actors_of(state):
    return jax.device_get({f: getattr(state, f) for f in Trainer.ACTOR_FIELDS if f != "key"})


def assert_trees_equal(a, b):
    flat_a, tree_a = jax.tree.flatten(a)
    flat_b, tree_b = jax.tree.flatten(b)
    assert tree_a == tree_b
    for x, y in zip(flat_a, flat_b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_the_proximity_penalty_reaches_the_training_envs():
    trainer = Trainer(preset("fast", num_envs=4, iterations_per_chunk=1, total_steps=4, proximity_penalty=3.0,
                             proximity_margin=2.0))
    assert (float(trainer.env_params.proximity_penalty), float(trainer.env_params.proximity_margin)) == (3.0, 2.0)
    assert float(Trainer(preset("fast", num_envs=4, iterations_per_chunk=1, total_steps=4)).env_params
                 .proximity_penalty) == 0.0


def test_the_collision_replay_keeps_the_transitions_that_end_in_a_collision_and_feeds_each_minibatch():
    from jaxnav import replay as R
    from jaxnav.dqn import Inflight

    config = preset("fast", num_envs=4, iterations_per_chunk=1, total_steps=4, batch_size=8, buffer_size=64,
                    learning_starts=1, hazard_fraction=0.25, hazard_buffer_size=16, updates_per_iteration=2)
    trainer = Trainer(config)
    state = trainer.init(jax.random.PRNGKey(0))
    assert int(state.hazard.size[0]) == 0 and Trainer(preset("fast")).config.hazard_fraction == 0.0
    d = trainer.obs_size
    # Rows: a collision, a completed mission, a negative step that goes on, an invalid collision.
    reward = jnp.array([-100.0, 60.0, -3.0, -100.0] + [1.0] * 4, jnp.float32)
    discount = jnp.array([0.0, 0.0, 0.99, 0.0] + [0.99] * 4, jnp.float32)
    action = jnp.arange(8, dtype=jnp.int32) % 5
    rows = {"obs": jnp.tile(jnp.arange(8, dtype=jnp.float32)[:, None], (1, d)), "action": action,
            "reward": reward, "next_obs": jnp.zeros((8, d), jnp.float32), "discount": discount}
    valid = jnp.array([True, True, True, False] + [True] * 4)
    handed = Inflight(rows=rows, valid=valid, any_done=jnp.bool_(True), env_steps=jnp.int32(100),
                      key=jax.random.PRNGKey(1))
    one = jax.tree.map(lambda x: x[0], state)  # seed 0
    after, _ = jax.jit(trainer._learn_iteration)(one, handed)
    assert int(after.hazard.size) == 1 and float(after.hazard.data["reward"][0]) == -100.0
    assert float(after.hazard.data["obs"][0, 0]) == 0.0  # row 0, the valid collision
    assert int(after.buffer.size) == 7
    # The first round(0.25 x 8) = 2 rows of each minibatch are the collision's; the rest uniform,
    # the very rows drawn without the collision replay.
    keys = jax.random.split(jax.random.PRNGKey(2), 3)
    mixed = trainer.minibatches(after.buffer, keys, after.hazard)
    plain = trainer.minibatches(after.buffer, keys)
    assert np.all(np.asarray(mixed["reward"][:, :2]) == -100.0)
    np.testing.assert_array_equal(np.asarray(mixed["reward"][:, 2:]), np.asarray(plain["reward"][:, 2:]))
    # An empty collision replay leaves the minibatch uniform.
    empty = trainer.minibatches(after.buffer, keys, R.init(jax.tree.map(lambda x: x[0], rows), 16))
    np.testing.assert_array_equal(np.asarray(empty["obs"]), np.asarray(plain["obs"]))


def test_the_agents_beam_count_reaches_its_envs_and_its_policy_file(tmp_path):
    from jaxnav.policy_file import load_policy
    from jaxnav.runs import export_state
    from tests.policies import random_weights

    config = preset("fast", num_envs=4, iterations_per_chunk=1, total_steps=4, num_beams=12, scan_history=1,
                    hidden=(8,))
    trainer = Trainer(config)
    assert trainer.env.env.num_beams == 12 and trainer.obs_size == 4 + 12 * 2
    weights = random_weights(num_beams=12, width=8, scan_history=1)
    _, manifest = load_policy(export_state(config, None, str(tmp_path / "p.npz"), weights=weights))
    assert manifest["observation"]["num_beams"] == 12 and manifest["architecture"]["obs_size"] == 28

"""TrainConfig: frozen, validated (every bad field named), JSON round trip, presets never
mutated, every field documented, and importable without JAX."""

import json
import dataclasses
import os
import subprocess
import sys

import pytest

from jaxnav.config import TRAIN_PRESETS, TrainConfig, field_help, preset
from tests.blocker import BLOCK

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_config_is_frozen_validated_and_never_mutated():
    before = dataclasses.replace(TRAIN_PRESETS["fast"])
    config = preset("fast", num_envs=8)
    assert TRAIN_PRESETS["fast"] == before and config.num_envs == 8 and TRAIN_PRESETS["fast"].num_envs != 8
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.num_envs = 4
    for bad, field in [({"num_envs": 0}, "num_envs"), ({"gamma": 1.5}, "gamma"), ({"loss": "l1"}, "loss"),
                       ({"vehicle": "wamv"}, "vehicle"), ({"hidden": ()}, "hidden"), ({"learning_rate": -1.0},
                                                                                        "learning_rate"),
                       ({"scan_history": -1}, "scan_history"), ({"drifting_prob": 1.5}, "drifting_prob"),
                       ({"encounter_prob": -0.1}, "encounter_prob"), ({"obstacle_speed_fraction": 2.0},
                                                                      "obstacle_speed_fraction"),
                       ({"obstacle_flicker": 0.2}, "obstacle_flicker need sensor_model true"),
                       ({"sensor_model": True, "spurious_echo_prob": 1.5}, "spurious_echo_prob"),
                       ({"sensor_model": 1}, "sensor_model must be true or false"),
                       ({"scan_memory": -1}, "scan_memory must be null or a non-negative integer"),
                       ({"validation_vehicles": ("agv", "tank")}, "validation_vehicles must be a list of vehicles"),
                       ({"validation_vehicles": "wamv"}, "validation_vehicles must be a list of vehicles"),
                       ({"proximity_penalty": -1.0}, "proximity_penalty must be in"),
                       ({"proximity_margin": 0.0}, "proximity_margin must be in"),
                       ({"num_beams": 0}, "num_beams must be a positive integer")]:
        with pytest.raises(ValueError, match=field):
            preset("fast", **bad)
    assert TrainConfig.from_json(config.to_json()) == config
    both = preset("fast", validation_vehicles=("agv", "wamv"))
    assert TrainConfig.from_json(json.loads(json.dumps(both.to_json()))) == both
    assert preset("fast", drifting_prob=None).drifting_prob is None  # null: the generator's own share
    with pytest.raises(ValueError, match="unknown training config keys: bogus"):
        TrainConfig.from_json(dict(config.to_json(), bogus=1))
    with pytest.raises(ValueError, match="unknown preset 'fastest'"):
        preset("fastest")
    # Never silently rounded up to a whole chunk.
    with pytest.raises(ValueError, match="total_steps 10 is not a whole number of chunks .* = 51200 decisions"):
        preset("fast", total_steps=10)


def test_every_field_is_documented_and_every_preset_is_valid():
    helps = field_help()
    assert list(helps) == [f.name for f in dataclasses.fields(TrainConfig)]
    assert all(text and len(text) < 120 for _, text in helps.values()), [k for k, (_, t) in helps.items() if not t]
    assert helps["num_envs"][0] == 512
    for config in TRAIN_PRESETS.values():
        assert config.validate() is config


def test_the_digest_names_the_config():
    a, b = preset("fast"), preset("fast", seed=1)
    assert a.digest() == preset("fast").digest() != b.digest()


def test_the_config_imports_without_jax():
    code = BLOCK + "from jaxnav.config import preset\nprint(preset('paper').hidden)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=ROOT))
    assert proc.returncode == 0 and proc.stdout.strip() == "(64, 64, 64)", proc.stderr[-2000:]

"""Benchmark of the learned policy's perception, batch 1 on this machine's CPU threads.

- ``policy_step_ms``: one observation to one waypoint through ``LearnedPolicy.propose``
  (resize, scaling, encoder, state inputs, decoder), the shipped model, as flown: with
  the mirrored observation in the same batch;
- ``policy_step_unmirrored_ms``: the same without the mirrored observation;
- ``deck_policy_step_ms``: a raw frame of the AI-deck (324 x 244, monochrome, the nominal
  lens) to a waypoint as ``flight.fly`` makes it: decoded, undistorted and reprojected
  onto the network's view (``NetworkView``), then ``policy_step_ms``'s step;
- ``default_encoder_ms``: the shipped compact encoder alone on its input;
- ``resnet50_encoder_ms``: the paper's Taskonomy ResNet-50 encoder (random weights: the
  cost does not depend on them) on a 256 x 256 input, in the same run;
- ``decoder_ms``: the decoder alone on ready features;
- ``resnet50_over_policy_step``: the ratio of the two.

All figures are medians.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable

import numpy as np

from flight.types import FlatState, Frame, Observation, VehicleState

REPEATS = 200
RESNET_REPEATS = 30


def _median_ms(call: Callable[[], object], repeats: int) -> float:
    for _ in range(3):
        call()  # warm-up
    times = []
    for _ in range(repeats):
        start_ns = time.perf_counter_ns()
        call()
        times.append((time.perf_counter_ns() - start_ns) / 1e6)
    return statistics.median(times)


def run() -> dict[str, float]:
    """The figures above."""
    import torch

    from flight.camera import FORMAT_RAW, NetworkView, decode_image
    from flight.sim_profile import load_sim_profile
    from perception.encoders import to_input
    from perception.files import SHIPPED_MODEL
    from perception.model import load_model
    from perception.network import state_vector
    from perception.policy import LearnedPolicy
    from perception.taskonomy import TaskonomyEncoder
    from sim.aideck_sensor import NOMINAL_LENS

    model = load_model(SHIPPED_MODEL)
    policy = LearnedPolicy(model)
    unmirrored = LearnedPolicy(model, mirror_average=False)
    rng = np.random.default_rng(0)
    size = model.input_size_px
    image = rng.integers(0, 256, (size, size, 3), dtype=np.uint8)
    state = VehicleState(
        0.0, np.zeros(3), np.array([0.3, 0.0, 0.0]), np.array([0, 0, 0, 1.0]), np.zeros(3)
    )
    observation = Observation(
        stamp_s=0.0,
        image=Frame(0.0, image),
        goal_heading_m=np.array([3.0, 1.0, 0.2]),
        velocity_heading_mps=np.array([0.3, 0.0, 0.0]),
        yaw_rate_radps=0.0,
        state=state,
        goal_world_m=np.array([3.0, 1.0, 1.2]),
        plan_start=FlatState.at_rest(np.zeros(3)),
    )
    lens = dataclasses.replace(NOMINAL_LENS, sensor="mono")
    view = NetworkView(lens, load_sim_profile().camera)
    raw = rng.integers(0, 256, (lens.height_px, lens.width_px), dtype=np.uint8).tobytes()

    def deck_step() -> object:
        rgb = decode_image(raw, lens.width_px, lens.height_px, FORMAT_RAW, lens.sensor)
        seen = view(Frame(0.0, rgb))
        return policy.propose(dataclasses.replace(observation, image=seen))

    encoder_input = to_input(image[None], size)
    features = model.encode(image[None])
    inputs = torch.from_numpy(
        state_vector(
            observation.goal_heading_m[None], observation.velocity_heading_mps[None], np.zeros(1)
        )
    )
    resnet = TaskonomyEncoder().eval()
    resnet_input = torch.rand(1, 3, 256, 256) * 2 - 1
    with torch.no_grad():
        step_ms = _median_ms(lambda: policy.propose(observation), REPEATS)
        unmirrored_ms = _median_ms(lambda: unmirrored.propose(observation), REPEATS)
        deck_ms = _median_ms(deck_step, REPEATS)
        encoder_ms = _median_ms(lambda: model.encoder(encoder_input), REPEATS)
        decoder_ms = _median_ms(lambda: model.decoder(features, inputs), REPEATS)
        resnet_ms = _median_ms(lambda: resnet(resnet_input), RESNET_REPEATS)
    return {
        "policy_step_ms": step_ms,
        "policy_step_unmirrored_ms": unmirrored_ms,
        "deck_policy_step_ms": deck_ms,
        "default_encoder_ms": encoder_ms,
        "resnet50_encoder_ms": resnet_ms,
        "decoder_ms": decoder_ms,
        "resnet50_over_policy_step": resnet_ms / step_ms,
        "threads": float(torch.get_num_threads()),
    }

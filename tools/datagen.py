"""``python -m tools.datagen``: DAgger data for the waypoint network, flown in the sim.

Round ``r`` of ``R`` flies the one navigation loop with a mixture policy: at every step
the expert's waypoint is flown with probability ``alpha_r = 1 - r / (R - 1)`` and the
network's otherwise (round 0 is the expert alone, the last round the network alone).
Every step is labelled by the expert, whoever flies. Each step also adds
``--views-per-step`` extra views: the camera moved a little off the flown pose
(position and heading noise), rendered and labelled by the expert there, so the network
learns how to come back to the expert's path (not flown). Most flights (``--repaint``)
are flown in a random look of their scene (``sim.appearance``: the training style's
texture kinds in random colours, or the ``--repaint-kinds`` given), so the network
learns shapes rather than paint; ``--relight`` lights flights by a random light
(``sim.lighting``), and ``--camera`` records the AI-deck's frames (``sim.aideck_sensor``;
given several camera models, each flight draws one).
After each round the network is retrained on all rounds so far (``perception.train``,
without its recoloured copies, which only the final training adds) and flies in the
next. ``--on-policy-rounds K`` adds K rounds after the decay flown by the network
alone, each with the same share of samples (DAgger's later iterations); raising K on
an existing folder extends it with new rounds. ``--network MODEL`` starts from a model
trained elsewhere (for instance on several folders): every round is flown by it alone,
or mixed with the expert at ``--network-alpha``, and no model is trained between rounds
(one further DAgger iteration).

Episodes are drawn per scene with the evaluation's sampler (``sim.episode_sampler``, seeds
apart from the evaluation's; its coarse fields and descent paths, which are cheaper) and
each is flown both ways, start to goal and back; a
flight ends at the goal, at a collision or at its time limit. The on-disk layout is in
``perception.dataset``; an interrupted run resumes when started again with the same
arguments and scene contents (finished flights are kept, the rest are flown again).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from flight.cli import ArgumentParser, at_least, fraction
from flight.config import ConfigError
from flight.frames import quat_to_yaw, world_to_heading, yaw_to_quat
from flight.interfaces import Policy
from flight.loop import NavigationLoop
from flight.sim_profile import (
    DEFAULT_PROFILE,
    CameraModel,
    SimProfile,
    add_camera_argument,
    load_sim_profile,
    with_camera,
)
from flight.types import Observation, Pose, Waypoint
from perception.dataset import (
    EXTRA_VIEW,
    FLOWN_BY_EXPERT,
    FLOWN_BY_NETWORK,
    RECORDED_DTYPES,
    count_samples,
    flight_path,
    load_samples,
    plan_start_row,
    read_manifest,
    write_flight,
    write_manifest,
)
from perception.files import DECODER_EPOCHS, DEFAULT_ENCODER, file_sha256
from perception.images import COMPACT_INPUT_PX, resize
from planning.expert import ExpertPolicy
from sim.appearance import REPAINT_KINDS, TRAIN_KINDS, SceneRepainter
from sim.batch import Batch, RayMissingError, add_ray_argument, require_ray
from sim.camera_mounts import draw_mount
from sim.episode_runner import with_time_limit
from sim.episode_sampler import COARSE_FACTOR, Episode, draw_episodes
from sim.lighting import draw_lighting
from sim.policies import make_sim_policy
from sim.scene import Scene
from sim.scene_content import scene_sha256
from sim.scene_files import load_scene, scene_names
from sim.world import StartBlockedError, WorldCamera, WorldPool

EPISODE_SEED_OFFSET = 1_000_000  # keeps data episodes apart from evaluation seeds
VIEW_NOISE_M = (0.15, 0.15, 0.08)
VIEW_NOISE_YAW_RAD = 0.5
VIEW_CLEARANCE_M = 0.12  # extra views keep the body this clear of obstacles
BATCH_EPISODES = 25  # episodes drawn per scene at a time (each flown both ways)


@dataclass(frozen=True)
class Flight:
    """One flight to record: an episode, flown forward or reversed, in a round."""

    round_index: int
    batch: int
    alpha: float
    episode: Episode
    reverse: bool
    model: str | None
    views_per_step: int
    data_dir: str
    repaint: float = 0.0
    repaint_kinds: tuple[str, ...] = TRAIN_KINDS
    relight: float = 0.0
    camera_jitter: float = 0.0
    cameras: tuple[CameraModel, ...] = ()
    """The camera models a flight draws one of (fewer than two: the profile's)."""

    @property
    def name(self) -> str:
        """``BBB-IIII-D``: batch, episode index in the batch, direction."""
        return f"{self.batch:03d}-{self.episode.index:04d}-{'r' if self.reverse else 'f'}"


def alpha(round_index: int, rounds: int) -> float:
    """Probability that the expert flies a step in round ``round_index`` of a decay over
    ``rounds`` (0 in the on-policy rounds after it)."""
    if round_index >= rounds:
        return 0.0
    return 1.0 if rounds == 1 else 1.0 - round_index / (rounds - 1)


class RecordingMixture:
    """The mixture policy of a DAgger round; it records every labelled sample."""

    name = "mixture"
    needs_image = True

    def __init__(
        self,
        expert: ExpertPolicy,
        network: Policy | None,
        alpha_value: float,
        camera: WorldCamera,
        views_per_step: int,
        rng: np.random.Generator,
    ) -> None:
        self._expert = expert
        self._network = network
        self._alpha = alpha_value
        self._camera = camera
        self._views = views_per_step
        self._rng = rng
        self._step = 0
        self.samples: dict[str, list[Any]] = {name: [] for name in RECORDED_DTYPES}

    def propose(self, observation: Observation) -> Waypoint:
        """The expert's or the network's waypoint; the expert's is recorded either way,
        with the extra views' (all labelled in one batch, :meth:`ExpertPolicy.propose_many`)."""
        assert observation.image is not None
        network = self._network
        flying = network if network is not None and self._rng.random() >= self._alpha else None
        drawn = [self._extra_view(observation) for _ in range(self._views)]
        views = [view for view in drawn if view is not None]
        labels = self._expert.propose_many([observation, *(moved for moved, _ in views)])
        chosen, by = labels[0], FLOWN_BY_EXPERT
        if flying is not None:
            chosen, by = flying.propose(observation), FLOWN_BY_NETWORK
        self._record(observation, observation.image.rgb, labels[0], by)
        for (moved, rgb), label in zip(views, labels[1:], strict=True):
            self._record(moved, rgb, label, EXTRA_VIEW)
        self._step += 1
        return chosen

    def _record(
        self, observation: Observation, image: np.ndarray, label: Waypoint, by: int
    ) -> None:
        self.samples["image"].append(resize(image, COMPACT_INPUT_PX))
        self.samples["goal_heading_m"].append(observation.goal_heading_m)
        self.samples["velocity_heading_mps"].append(observation.velocity_heading_mps)
        self.samples["yaw_rate_radps"].append(observation.yaw_rate_radps)
        self.samples["expert_waypoint"].append(label.as_array())
        self.samples["flown_by"].append(by)
        self.samples["step"].append(self._step)
        self.samples["position_m"].append(observation.state.position_m)
        self.samples["quat_xyzw"].append(observation.state.quat_xyzw)
        self.samples["plan_start"].append(plan_start_row(observation.plan_start))

    def _extra_view(self, observation: Observation) -> tuple[Observation, np.ndarray] | None:
        """The observation and the rendered view from a pose near the flown one (None
        where it is not clear of obstacles)."""
        state = observation.state
        offset = self._rng.normal(0.0, VIEW_NOISE_M)
        turn = float(self._rng.uniform(-VIEW_NOISE_YAW_RAD, VIEW_NOISE_YAW_RAD))
        position = state.position_m + offset
        maps = self._expert.maps
        clearance = maps.obstacle_distance.sample(position[None])[0] - maps.vehicle_radius_m
        if clearance < VIEW_CLEARANCE_M:
            return None
        yaw = quat_to_yaw(state.quat_xyzw) + turn
        quat = yaw_to_quat(yaw)
        start = observation.plan_start
        moved = Observation(
            stamp_s=observation.stamp_s,
            image=None,
            goal_heading_m=world_to_heading(observation.goal_world_m - position, yaw),
            velocity_heading_mps=world_to_heading(state.velocity_mps, yaw),
            yaw_rate_radps=observation.yaw_rate_radps,
            state=replace(state, position_m=position, quat_xyzw=quat),
            goal_world_m=observation.goal_world_m,
            plan_start=replace(
                start, position_m=start.position_m + offset, yaw_rad=start.yaw_rad + turn
            ),
        )
        rgb, _ = self._camera.render(Pose(observation.stamp_s, position, quat))
        return moved, rgb


@dataclass(frozen=True)
class FlightRecord:
    """What one flight gives: its samples (arrays of :data:`RECORDED_DTYPES`) and its metadata.

    ``samples`` is None when the flight's start was blocked (nothing is written for it)."""

    flight: Flight
    samples: dict[str, np.ndarray] | None
    meta: dict[str, Any]

    @property
    def count(self) -> int:
        """Samples recorded."""
        return 0 if self.samples is None else len(self.samples["step"])

    def write(self) -> int:
        """Write the flight's file (none for a blocked start); the number of samples."""
        if self.samples is not None:
            path = flight_path(
                Path(self.flight.data_dir),
                self.flight.round_index,
                str(self.meta["scene"]),
                self.flight.name,
            )
            write_flight(path, self.samples, self.meta)
        return self.count


def record_flight(
    profile: SimProfile,
    scene: Scene,
    flight: Flight,
    network: Policy | None,
    worlds: WorldPool,
) -> FlightRecord:
    """Fly one flight in a world of ``worlds`` and return its samples (none if its start
    is blocked)."""
    episode = flight.episode
    start, goal = episode.start_m, episode.goal_m
    yaw = episode.start_yaw_rad
    if flight.reverse:
        start, goal = goal, start
        yaw = float(np.arctan2(start[1] - goal[1], start[0] - goal[0]))
    profile = with_time_limit(profile, episode.geodesic_m)
    # Nothing is recorded after arrival: end the flight there instead of hovering on.
    profile = replace(profile, navigation=replace(profile.navigation, hover_after_s=0.0))
    seed = episode.seed * 10_007 + episode.index * 2 + int(flight.reverse)
    expert = make_sim_policy("expert", profile, scene, seed)
    assert isinstance(expert, ExpertPolicy)
    rng = np.random.default_rng(seed)
    repainted = rng.random() < flight.repaint
    try:
        world = worlds.world(scene, "repainted" if repainted else "own", start, yaw)
    except StartBlockedError:
        return FlightRecord(flight, None, {"scene": scene.name})
    drawn: dict[str, str] = {}
    if len(flight.cameras) > 1:  # no draw with one: as before
        camera = flight.cameras[int(rng.integers(len(flight.cameras)))]
        world.use_camera_model(camera)
        drawn["camera_model"] = camera
    if repainted:
        bodies = [*world.obstacle_ids, world.physics.floor_id]
        client = world.physics.client
        SceneRepainter(client, bodies, rng, flight.repaint_kinds, world.textures).repaint()
    if flight.camera_jitter and rng.random() < flight.camera_jitter:  # no draw at 0: as before
        world.mount(draw_mount(profile.camera, rng))
    if flight.relight and rng.random() < flight.relight:  # likewise; lights the mounted camera
        world.light(draw_lighting(rng))
    mixture = RecordingMixture(
        expert, network, flight.alpha, world.camera, flight.views_per_step, rng
    )
    loop = NavigationLoop(
        world.vehicle, world.camera, world.clock, mixture, profile.navigation, [world.collision]
    )
    loop.fly_to(goal)
    samples = {
        name: np.asarray(values, dtype=RECORDED_DTYPES[name])
        for name, values in mixture.samples.items()
    }
    meta = {
        "goal_m": np.asarray(goal, dtype=np.float64),
        "scene": scene.name,
        "episode": flight.name,
        "seed": seed,
        "round": flight.round_index,
        **drawn,
    }
    return FlightRecord(flight, samples, meta)


_worker: dict[str, Any] = {}


def _init_worker(config: str, camera_model: CameraModel, models: dict[str, bytes]) -> None:
    """A worker's profile and networks (each model file's bytes, keyed by its path: the
    driver ships them, so the workers need not see its files)."""
    _worker["profile"] = with_camera(load_sim_profile(config), camera_model)
    if "worlds" in _worker:  # a Ray worker kept from an earlier round
        _worker["worlds"].close()
    _worker["worlds"] = WorldPool(_worker["profile"])
    _worker["scenes"] = {}
    _worker["networks"] = {}
    if not models:
        return  # an expert-only round: torch (2.5 s of start-up) is not imported
    from perception.model import load_model
    from perception.policy import LearnedPolicy, use_threads

    use_threads(1)
    with tempfile.TemporaryDirectory() as folder:
        for index, (path, data) in enumerate(models.items()):
            copy = Path(folder) / f"model-{index}.pt"
            copy.write_bytes(data)
            _worker["networks"][path] = LearnedPolicy(load_model(copy))


def _fly(flight: Flight) -> FlightRecord:
    scenes: dict[str, Scene] = _worker["scenes"]
    name = flight.episode.scene
    if name not in scenes:
        scenes[name] = load_scene(name)
    network = None if flight.model is None else _worker["networks"][flight.model]
    return record_flight(_worker["profile"], scenes[name], flight, network, _worker["worlds"])


def _draw(task: tuple[str, int, int]) -> list[Episode]:
    scene, count, seed = task
    return draw_episodes(_worker["profile"], [scene], count, seed, coarse=True)


def sampling(profile: SimProfile) -> dict[str, Any]:
    """How this code draws and labels samples, for the manifest (data made before it
    used the evaluation's A* episodes, the expert's fine field and A* path, and hovered a
    second after arrival)."""
    return {
        "episodes": f"sim.episode_sampler coarse (fields {COARSE_FACTOR}x coarser, descent paths)",
        "expert": asdict(profile.expert),
        "after_arrival": "the flight ends on arrival",
    }


def episode_seed(seed: int, round_index: int, batch: int) -> int:
    """The drawing seed of a batch of episodes, apart from the evaluation's seeds."""
    return EPISODE_SEED_OFFSET + seed * 100_000 + round_index * 1_000 + batch


def generate(
    scenes: list[str],
    samples_per_scene: int,
    rounds: int,
    views_per_step: int,
    seed: int,
    workers: int,
    out: Path,
    config: Path = DEFAULT_PROFILE,
    encoder: Path | None = None,
    epochs: int = DECODER_EPOCHS,
    batch_episodes: int = BATCH_EPISODES,
    repaint: float = 0.0,
    on_policy_rounds: int = 0,
    network: Path | None = None,
    repaint_kinds: tuple[str, ...] = TRAIN_KINDS,
    network_alpha: float = 0.0,
    ray_address: str | None = None,
    final_model: bool = True,
    camera_model: CameraModel | Sequence[CameraModel] | None = None,
    relight: float = 0.0,
    camera_jitter: float = 0.0,
) -> dict[str, Any]:
    """Generate (or resume) the data and the per-round models; the manifest.

    Episodes are drawn ``batch_episodes`` per scene at a time until each scene has its
    share of samples in the round. A flight is flown in a random look of its scene
    (``sim.appearance``, textures of ``repaint_kinds``) with probability ``repaint``.
    ``on_policy_rounds`` rounds flown by the network alone follow the ``rounds`` of the
    decay; it may grow between runs.
    With ``network`` every round is flown by that model, mixed with the expert at
    ``network_alpha`` (0: the model alone), and none is trained. Without ``final_model``
    no model is trained after the last round (each round's model is trained when the
    next round needs it, so a folder extended later still gets it). Flights run on a
    local pool of ``workers`` processes, or on Ray at ``ray_address`` (:mod:`sim.batch`);
    the model a round flies is shipped to the workers, and every file is written here.
    ``camera_model`` replaces the profile's (the images are its frames in the network's
    view); given several, each flight draws one. A flight is lit by a random light
    (``sim.lighting``) with probability ``relight``, and with a camera off its nominal
    (``sim.camera_mounts``) with probability ``camera_jitter``.

    Raises:
        ValueError: ``out`` holds data made with other settings.
    """
    encoder = encoder or DEFAULT_ENCODER
    settings = {
        "scenes": scenes,
        "samples_per_scene": samples_per_scene,
        "rounds": rounds,
        "views_per_step": views_per_step,
        "seed": seed,
        "config": str(config),
        "encoder": str(encoder),
        "epochs": epochs,
        "batch_episodes": batch_episodes,
        "repaint": repaint,
    }
    settings["scenes_sha256"] = {name: scene_sha256(load_scene(name)) for name in scenes}
    cameras = (
        (camera_model,)
        if camera_model is None or isinstance(camera_model, str)
        else tuple(camera_model)
    )
    camera = with_camera(load_sim_profile(config), cameras[0]).camera_model
    if len(cameras) > 1:
        settings["camera_model"] = list(cameras)
    elif camera != "ideal":  # only then: folders made before the flag still resume
        settings["camera_model"] = camera
    if relight:  # likewise
        settings["relight"] = relight
    if camera_jitter:
        settings["camera_jitter"] = camera_jitter
    if repaint_kinds != TRAIN_KINDS:  # only then: folders made before the flag still resume
        settings["repaint_kinds"] = list(repaint_kinds)
    if network is not None:
        settings["network"] = str(network)
        settings["network_sha256"] = file_sha256(network)
        if network_alpha:  # only then: folders made before the flag still resume
            settings["network_alpha"] = network_alpha
    manifest = read_manifest(out)
    if manifest and manifest.get("settings") != settings:
        raise ValueError(
            f"{out} holds data made with other settings ({manifest.get('settings')}); "
            "use another --out or the same arguments"
        )
    manifest = {
        "version": 1,
        "settings": settings,
        **manifest,
        "sampling": sampling(load_sim_profile(config)),
        "on_policy_rounds": on_policy_rounds,
        "rounds": [],
    }
    total_rounds = rounds + on_policy_rounds
    started_s = time.monotonic()
    previous_s = float(manifest.get("generation_s", 0.0))
    target = -(-samples_per_scene // rounds)
    folders = {scene: load_scene(scene).name for scene in scenes}  # names, or paths to YAML
    progress = tqdm(total=target * total_rounds * len(scenes), desc="samples", unit="sample")
    for round_index in range(total_rounds):
        model = network
        if network is None and round_index:
            model = _round_model(out, round_index - 1, encoder, epochs, seed)
        round_alpha = network_alpha if network is not None else alpha(round_index, rounds)
        counts = {
            scene: count_samples(
                sorted((out / f"round_{round_index}" / folders[scene]).glob("*.npz"))
            )
            for scene in scenes
        }
        progress.update(sum(min(c, target) for c in counts.values()))
        models = {} if model is None else {str(model): model.read_bytes()}
        initargs = (str(config), camera, models)
        with Batch(workers, _init_worker, initargs, ray_address) as pool:
            batch = 0
            while any(counts[scene] < target for scene in scenes):
                lacking = [scene for scene in scenes if counts[scene] < target]
                drawn = pool.map(
                    _draw,
                    [(s, batch_episodes, episode_seed(seed, round_index, batch)) for s in lacking],
                )
                flights = [
                    Flight(
                        round_index,
                        batch,
                        round_alpha,
                        episode,
                        reverse,
                        None if model is None else str(model),
                        views_per_step,
                        str(out),
                        repaint,
                        repaint_kinds,
                        relight,
                        camera_jitter,
                        cameras if len(cameras) > 1 else (),
                    )
                    for episodes in drawn
                    for episode in episodes
                    for reverse in (False, True)
                ]
                todo = [
                    f
                    for f in flights
                    if not flight_path(out, round_index, folders[f.episode.scene], f.name).exists()
                ]
                for record in pool.imap_unordered(_fly, todo):
                    scene = record.flight.episode.scene
                    before = counts[scene]
                    counts[scene] += record.write()
                    progress.set_postfix_str(f"round {round_index} batch {batch}", refresh=False)
                    progress.update(max(0, min(counts[scene], target) - min(before, target)))
                batch += 1
        files = sorted((out / f"round_{round_index}").glob("*/*.npz"))
        summary = _round_summary(round_index, round_alpha, files)
        if network is not None:
            summary["model"] = str(network)
        elif final_model or round_index < total_rounds - 1:
            summary["model"] = str(_round_model(out, round_index, encoder, epochs, seed))
        manifest["rounds"].append(summary)
        manifest["generation_s"] = round(previous_s + time.monotonic() - started_s, 1)
        write_manifest(out, manifest)
    progress.close()
    return manifest


def _round_model(out: Path, round_index: int, encoder: Path, epochs: int, seed: int) -> Path:
    """The model trained on rounds 0 to ``round_index`` of ``out``, trained now if missing
    (the next round's flights are not there yet)."""
    path = out / "models" / f"round_{round_index}.pt"
    if not path.exists():
        from perception.train import train_model  # torch, only where a round trains

        train_model(out, path, encoder, epochs, seed, colour_copies=0)
    return path


def _round_summary(round_index: int, round_alpha: float, files: list[Path]) -> dict[str, Any]:
    samples = load_samples(files)
    return {
        "round": round_index,
        "alpha": round_alpha,
        "flights": len(files),
        "samples": len(samples),
        "flown_by_network": int((samples.flown_by == FLOWN_BY_NETWORK).sum()),
        "extra_views": int((samples.flown_by == EXTRA_VIEW).sum()),
    }


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of ``tools.datagen``."""
    parser = ArgumentParser(
        prog="python -m tools.datagen",
        description=__doc__,
    )
    parser.add_argument("--scenes", nargs="+", default=["train"], help="scene sets or names")
    parser.add_argument(
        "--samples", type=at_least(1), default=20_000, help="samples per scene, over all rounds"
    )
    parser.add_argument("--out", type=Path, required=True, help="data folder")
    parser.add_argument("--workers", type=at_least(1), default=2, help="flight processes")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the episodes, the looks and the views"
    )
    parser.add_argument(
        "--rounds", type=at_least(1), default=4, help="DAgger rounds (alpha 1 to 0)"
    )
    parser.add_argument(
        "--on-policy-rounds",
        type=at_least(0),
        default=0,
        help="further rounds flown by the network alone (may grow on an existing folder)",
    )
    parser.add_argument(
        "--views-per-step",
        type=at_least(0),
        default=2,
        help="extra off-path views labelled per step",
    )
    parser.add_argument(
        "--network",
        type=Path,
        metavar="MODEL",
        help="fly every round with this model alone and train none (a further DAgger "
        "iteration from a model trained elsewhere)",
    )
    parser.add_argument(
        "--network-alpha",
        type=fraction(),
        default=0.0,
        help="with --network: fly the expert's waypoint at this fraction of the steps",
    )
    parser.add_argument("--encoder", type=Path, help="compact encoder checkpoint")
    parser.add_argument(
        "--epochs", type=at_least(1), default=DECODER_EPOCHS, help="decoder epochs per retraining"
    )
    parser.add_argument(
        "--batch-episodes",
        type=at_least(1),
        default=BATCH_EPISODES,
        help="episodes drawn per scene at a time, each flown both ways",
    )
    parser.add_argument(
        "--repaint",
        type=fraction(),
        default=0.75,
        help="fraction of flights flown in a random look of their scene (sim.appearance)",
    )
    parser.add_argument(
        "--relight",
        type=fraction(),
        default=0.0,
        help="fraction of flights lit by a random light: direction, colour, shading (sim.lighting)",
    )
    parser.add_argument(
        "--camera-jitter",
        type=fraction(),
        default=0.0,
        help="fraction of flights flown with the camera off its nominal: field of view, "
        "pitch, height (sim.camera_mounts)",
    )
    parser.add_argument(
        "--repaint-kinds",
        nargs="+",
        choices=REPAINT_KINDS,
        default=list(TRAIN_KINDS),
        metavar="KIND",
        help=f"texture kinds of the random looks (default: the training style's; "
        f"allowed: {', '.join(REPAINT_KINDS)})",
    )
    parser.add_argument(
        "--config", type=Path, default=DEFAULT_PROFILE, help="simulated-flight profile YAML"
    )
    parser.add_argument(
        "--no-final-model",
        dest="final_model",
        action="store_false",
        help="train no model after the last round (for data that a later training "
        "takes on together with other folders)",
    )
    add_camera_argument(parser, several=True)
    add_ray_argument(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Generate the data; exit 2 on bad input."""
    args = parse_args(argv)
    if args.ray is not None:
        try:
            require_ray()
        except RayMissingError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    if args.network is not None and not args.network.is_file():
        print(f"error: --network {args.network}: no such model file", file=sys.stderr)
        return 2
    if args.network_alpha and args.network is None:
        print("error: --network-alpha needs --network MODEL", file=sys.stderr)
        return 2
    try:
        scenes = [name for token in args.scenes for name in scene_names(token)]
        load_sim_profile(args.config)
        manifest = generate(
            scenes,
            args.samples,
            args.rounds,
            args.views_per_step,
            args.seed,
            args.workers,
            args.out,
            args.config,
            args.encoder,
            args.epochs,
            args.batch_episodes,
            args.repaint,
            args.on_policy_rounds,
            args.network,
            tuple(args.repaint_kinds),
            args.network_alpha,
            args.ray,
            args.final_model,
            args.camera,
            args.relight,
            args.camera_jitter,
        )
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    total = sum(r["samples"] for r in manifest["rounds"])
    print(f"{total} samples in {args.out} ({manifest['generation_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

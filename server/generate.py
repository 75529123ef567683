"""Dataset generation: many scripted episodes in parallel worker processes, written to the store.

``pancake generate --episodes N --workers W --seed S`` plays episodes ``0 .. N-1`` of a dataset. Episode
``i`` is fully determined by ``(seed, i)``: its style, task parameters, kitchen seed and its id
(a UUID5 of dataset, seed, index and attempt), so a re-run with the same seed adds only what is missing
(resumable), and any worker pool, local or Ray, gives the same episodes. An episode that a killed run
left behind is marked ``aborted`` by the store (kept, never deleted) and played again as a new attempt.
The physics labels every episode; nothing here sets an outcome.
"""

from __future__ import annotations

import multiprocessing
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from server.store import EpisodeFilter, Store
from sim.episode import EpisodeStatus, Phase

EPISODE_NAMESPACE = uuid.UUID("6f1d8a62-4d0e-4c55-9a57-2f0f0c6b9e11")
"""UUID5 namespace of generated episode ids."""


@dataclass(frozen=True)
class GenerationSpec:
    """What to generate: ``episodes`` episodes of ``phase`` named ``dataset``, from ``seed``.

    ``styles`` are drawn uniformly per episode (seeded) from the named player styles.
    """

    dataset: str
    episodes: int
    seed: int
    phase: str = "flip"
    styles: tuple[str, ...] = ("careful", "steady", "hasty", "clumsy")

    def __post_init__(self) -> None:
        from sim.config import PhaseSelect
        from sim.players.styles import get_style

        if not self.dataset or not self.dataset.strip():
            raise ValueError("dataset: a dataset needs a name")
        if self.episodes < 0:
            raise ValueError(f"episodes: must be >= 0, got {self.episodes}")
        if self.seed < 0:
            raise ValueError(f"seed: must be >= 0, got {self.seed}")
        object.__setattr__(self, "phase", PhaseSelect(self.phase).value)
        if not self.styles:
            raise ValueError("styles: name at least one player style")
        for name in self.styles:
            get_style(name)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to play: its index in the dataset, attempt, derived seeds, style and id."""

    dataset: str
    index: int
    attempt: int
    dataset_seed: int
    phase: str
    style: str
    episode_seed: int
    episode_id: str


def plan_task(spec: GenerationSpec, index: int, attempt: int = 0) -> EpisodeTask:
    """The task for episode ``index``: a pure function of the spec, the index and the attempt."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    style = spec.styles[int(rng.integers(len(spec.styles)))]
    episode_seed = int(rng.integers(2**31 - 1))
    name = f"{spec.dataset}/{spec.seed}/{spec.phase}/{index}/{attempt}"
    return EpisodeTask(
        dataset=spec.dataset,
        index=index,
        attempt=attempt,
        dataset_seed=spec.seed,
        phase=spec.phase,
        style=style,
        episode_seed=episode_seed,
        episode_id=uuid.uuid5(EPISODE_NAMESPACE, name).hex,
    )


def pending_tasks(store: Store, spec: GenerationSpec) -> list[EpisodeTask]:
    """Tasks still to play: indices without a complete episode, each at its next attempt number."""
    done: set[int] = set()
    attempts: Counter[int] = Counter()
    for summary in store.list_episodes(EpisodeFilter(dataset=spec.dataset)):
        generation = summary.meta.player_params.get("generation") or {}
        if generation.get("seed") != spec.seed or generation.get("phase") != spec.phase:
            continue
        index = generation.get("index")
        attempts[index] += 1
        if summary.meta.status is EpisodeStatus.COMPLETE:
            done.add(index)
    return [plan_task(spec, i, attempts[i]) for i in range(spec.episodes) if i not in done]


@dataclass(frozen=True)
class EpisodeOutcome:
    """What a worker reports back about one played episode."""

    index: int
    episode_id: str
    style: str
    status: str
    results: dict[str, str]  # phase -> "ok" or the failure kind
    duration_s: float  # simulated seconds
    wall_s: float


def run_task(store_url: str, task: EpisodeTask) -> EpisodeOutcome:
    """Play one task in this process and write it to the store (the worker function)."""
    from server.store import EpisodeWriter
    from sim.players.session import play_scripted_episode

    store = Store.open(store_url, recover=False)
    try:
        start = time.perf_counter()
        meta, _ = play_scripted_episode(
            sink=EpisodeWriter(store),
            phase=task.phase,
            style=task.style,
            seed=task.episode_seed,
            episode_id=task.episode_id,
            dataset=task.dataset,
            generation={
                "seed": task.dataset_seed,
                "index": task.index,
                "attempt": task.attempt,
                "phase": task.phase,
            },
        )
        summary = store.summary(task.episode_id)
    finally:
        store.close()
    results = {
        r.phase.value: (r.failure.value if r.failure else r.outcome.value) for r in summary.meta.results
    }
    return EpisodeOutcome(
        index=task.index,
        episode_id=task.episode_id,
        style=task.style,
        status=summary.meta.status.value,
        results=results,
        duration_s=summary.n_frames / meta.frame_rate_hz,
        wall_s=time.perf_counter() - start,
    )


def _run_star(args: tuple[str, EpisodeTask]) -> EpisodeOutcome:
    return run_task(*args)


def run_local(store_url: str, tasks: Sequence[EpisodeTask], workers: int) -> Iterator[EpisodeOutcome]:
    """Play ``tasks`` on a pool of ``workers`` processes (spawned: pybullet and taichi are not fork-safe)."""
    if workers <= 1:
        for task in tasks:
            yield run_task(store_url, task)
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(workers, maxtasksperchild=50) as pool:
        yield from pool.imap_unordered(_run_star, [(store_url, t) for t in tasks])


def run_ray(store_url: str, tasks: Sequence[EpisodeTask], address: str) -> Iterator[EpisodeOutcome]:
    """Play ``tasks`` on a Ray cluster at ``address`` (the ``ray`` extra); results as they finish."""
    try:
        import ray
    except ImportError:
        raise ValueError("--ray-address needs Ray: pip install 'pancake-kitchen[ray]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(run_task)
    pending = [remote.remote(store_url, t) for t in tasks]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield ray.get(ready[0])


@dataclass
class DatasetCard:
    """Counts of a generated dataset, per outcome and failure kind and per style, with its command."""

    dataset: str
    command: str
    episodes: int = 0
    aborted: int = 0
    results: dict[str, Counter] = field(default_factory=dict)  # phase -> Counter of ok/failure kind
    by_style: dict[str, Counter] = field(default_factory=dict)  # style -> Counter of overall result
    durations: list[float] = field(default_factory=list)
    wall_s: float = 0.0

    def add(self, summary) -> None:
        meta = summary.meta
        self.episodes += 1
        if meta.status is EpisodeStatus.ABORTED:
            self.aborted += 1
        for phase in Phase:
            result = meta.result(phase)
            if result is not None:
                label = result.failure.value if result.failure else result.outcome.value
                self.results.setdefault(phase.value, Counter())[label] += 1
        style = (meta.player_params or {}).get("style", "?")
        self.by_style.setdefault(style, Counter())[meta.outcome.value] += 1
        self.durations.append(summary.n_frames / meta.frame_rate_hz)

    def markdown(self) -> str:
        lines = [f"# Dataset `{self.dataset}`", "", f"Made by: `{self.command}`", ""]
        lines.append(f"{self.episodes} complete episodes ({self.aborted} aborted attempts not counted).")
        for phase, counts in sorted(self.results.items()):
            lines += ["", f"## {phase}", "", "| result | episodes |", "| --- | ---: |"]
            lines += [f"| {label} | {n} |" for label, n in counts.most_common()]
        lines += ["", "## by style", "", "| style | ok | failed |", "| --- | ---: | ---: |"]
        for style, counts in sorted(self.by_style.items()):
            lines.append(f"| {style} | {counts['ok']} | {counts['failed']} |")
        if self.durations:
            d = np.asarray(self.durations)
            lines += [
                "",
                f"Episode duration: mean {d.mean():.2f} s, min {d.min():.2f} s, max {d.max():.2f} s "
                f"({d.sum() / 60:.1f} simulated minutes in all).",
            ]
        return "\n".join(lines) + "\n"


def dataset_card(store: Store, dataset: str, command: str) -> DatasetCard:
    """The card of ``dataset`` as the store holds it (complete episodes only)."""
    card = DatasetCard(dataset=dataset, command=command)
    for summary in store.list_episodes(EpisodeFilter(dataset=dataset)):
        if summary.meta.status is EpisodeStatus.COMPLETE:
            card.add(summary)
        elif summary.meta.status is EpisodeStatus.ABORTED:
            card.aborted += 1
    return card


def generate(
    store: Store,
    store_url: str,
    spec: GenerationSpec,
    workers: int = 1,
    ray_address: str | None = None,
    on_result: Callable[[EpisodeOutcome], None] | None = None,
) -> list[EpisodeOutcome]:
    """Play every pending episode of ``spec`` and return what was played this run."""
    tasks = pending_tasks(store, spec)
    runner = run_ray(store_url, tasks, ray_address) if ray_address else run_local(store_url, tasks, workers)
    played = []
    for outcome in runner:
        played.append(outcome)
        if on_result is not None:
            on_result(outcome)
    return played

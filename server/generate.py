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
import os
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from server.store import EpisodeFilter, Store
from sim.episode import EpisodeStatus, FailureKind, Phase

EPISODE_NAMESPACE = uuid.UUID("6f1d8a62-4d0e-4c55-9a57-2f0f0c6b9e11")
"""UUID5 namespace of generated episode ids."""


@dataclass(frozen=True)
class Quota:
    """``count`` episodes whose result is one of ``labels`` (``ok`` or failure kinds, e.g. ``fell_off``)."""

    labels: frozenset[str]
    count: int

    @classmethod
    def parse(cls, text: str) -> Quota:
        """``"ok=26"`` or ``"pushed_off,fell_off=19"``."""
        labels, sep, count = text.partition("=")
        names = frozenset(label.strip() for label in labels.split(",") if label.strip())
        if not sep or not names or not count.strip().isdigit():
            raise ValueError(
                f"quota {text!r}: expected LABEL[,LABEL...]=COUNT, e.g. ok=26 or pushed_off,fell_off=19"
            )
        known = {"ok"} | {f.value for f in FailureKind}
        if names - known:
            raise ValueError(
                f"quota {text!r}: unknown results {sorted(names - known)}; known: {sorted(known)}"
            )
        return cls(names, int(count))


@dataclass(frozen=True)
class GenerationSpec:
    """What to generate: ``episodes`` episodes of ``phase`` named ``dataset``, from ``seed``.

    ``styles`` are drawn uniformly per episode (seeded) from the named player styles. With ``quotas``
    (a class balance such as the paper's 26 ok and 19 pushed or fell off), episodes are played in index
    order into the pool ``<dataset>.pool`` until the quotas are filled or ``episodes`` indices are used,
    and the dataset is the first episodes, in index order, that fit a quota: a choice made on the
    physics' labels, deterministic for the seed. The rest stay in the pool (kept, never deleted). The
    label is the flip's result for flip and both, the pour's for pour.
    """

    dataset: str
    episodes: int
    seed: int
    phase: str = "flip"
    styles: tuple[str, ...] = ("careful", "steady", "hasty", "clumsy")
    quotas: tuple[Quota, ...] = ()

    @property
    def pool(self) -> str:
        """Where quota generation plays its episodes before choosing the dataset's."""
        return f"{self.dataset}.pool"

    @property
    def target_dataset(self) -> str:
        """The dataset new episodes are written to."""
        return self.pool if self.quotas else self.dataset

    @property
    def quota_phase(self) -> Phase:
        return Phase.POUR if self.phase == "pour" else Phase.FLIP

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
        dataset=spec.target_dataset,
        index=index,
        attempt=attempt,
        dataset_seed=spec.seed,
        phase=spec.phase,
        style=style,
        episode_seed=episode_seed,
        episode_id=uuid.uuid5(EPISODE_NAMESPACE, name).hex,
    )


def _generated(store: Store, spec: GenerationSpec) -> list:
    """Summaries of this spec's episodes (seed and phase match) in the dataset and its pool."""
    names = [spec.dataset, spec.pool] if spec.quotas else [spec.dataset]
    out = []
    for name in names:
        for summary in store.list_episodes(EpisodeFilter(dataset=name)):
            generation = summary.meta.player_params.get("generation") or {}
            if generation.get("seed") == spec.seed and generation.get("phase") == spec.phase:
                out.append(summary)
    return out


def pending_tasks(store: Store, spec: GenerationSpec, upto: int | None = None) -> list[EpisodeTask]:
    """Tasks still to play among indices ``0 .. min(upto, episodes) - 1``: those without a complete
    episode, each at its next attempt number."""
    done: set[int] = set()
    attempts: Counter[int] = Counter()
    for summary in _generated(store, spec):
        index = summary.meta.player_params["generation"].get("index")
        attempts[index] += 1
        if summary.meta.status is EpisodeStatus.COMPLETE:
            done.add(index)
    end = spec.episodes if upto is None else min(upto, spec.episodes)
    return [plan_task(spec, i, attempts[i]) for i in range(end) if i not in done]


def assign_quotas(store: Store, spec: GenerationSpec) -> bool:
    """Choose the dataset's episodes: walk complete episodes in index order (up to the first index
    not yet complete) and keep each whose label fits a quota with room. Returns whether every quota
    is full."""
    complete = {
        s.meta.player_params["generation"]["index"]: s
        for s in _generated(store, spec)
        if s.meta.status is EpisodeStatus.COMPLETE
    }
    room = [q.count for q in spec.quotas]
    keep, pool = [], []
    index = 0
    while index in complete:
        summary = complete[index]
        result = summary.meta.result(spec.quota_phase)
        label = None if result is None else (result.failure.value if result.failure else result.outcome.value)
        slot = next((i for i, q in enumerate(spec.quotas) if label in q.labels and room[i] > 0), None)
        if slot is None:
            pool.append(summary.meta.episode_id)
        else:
            room[slot] -= 1
            keep.append(summary.meta.episode_id)
        index += 1
    pool += [s.meta.episode_id for i, s in complete.items() if i >= index]
    store.assign_dataset(keep, spec.dataset)
    store.assign_dataset(pool, spec.pool)
    return not any(room)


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
    """Play ``tasks`` on a Ray cluster at ``address`` (the ``ray`` extra; ``local`` starts one on this
    machine); results as they finish. Every worker must reach the store at ``store_url``: a shared
    PostgreSQL for a real cluster."""
    try:
        import ray
    except ImportError:
        raise ValueError("--ray-address needs Ray: pip install 'pancake-kitchen[ray]'") from None
    options: dict = {"ignore_reinit_error": True, "log_to_driver": False}
    if address == "local":
        # a one-machine cluster, for trying Ray out and for tests: loopback only, no dashboard
        options |= {"include_dashboard": False, "_node_ip_address": "127.0.0.1"}
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # and it reports nothing anywhere
    ray.init(address=address, **options)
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
    """Play every pending episode of ``spec`` (with quotas: until they are full) and return what was
    played this run."""

    def run(tasks: list[EpisodeTask]) -> Iterator[EpisodeOutcome]:
        return run_ray(store_url, tasks, ray_address) if ray_address else run_local(store_url, tasks, workers)

    played: list[EpisodeOutcome] = []

    def play(tasks: list[EpisodeTask]) -> None:
        for outcome in run(tasks):
            played.append(outcome)
            if on_result is not None:
                on_result(outcome)

    if not spec.quotas:
        play(pending_tasks(store, spec))
        return played
    batch = max(8, 2 * workers)
    upto = 0
    while not assign_quotas(store, spec) and upto < spec.episodes:
        upto += batch
        play(pending_tasks(store, spec, upto=upto))
    return played

"""Saving and loading a trained detector without executing code on load.

A model file is one ``.npz`` archive read with ``allow_pickle=False``: plain numeric arrays (the
standardisation, each detector's tree arrays or naive Bayes parameters, the HMM's parameters) plus
two JSON documents stored as strings — ``spec`` (the eq. 10 parameters and the detectors' kinds) and
``card`` (the model card: phase, training episode ids, metrics, software versions, creation time).
Nothing in it can run code: no pickle, no joblib.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from predictor.defaults import default_model_path, packaged_model_file
from predictor.fast_trees import FastForest, FastGaussianNB
from predictor.online import DetectorSpec
from predictor.training import OutcomePredictor, state_key

FORMAT_NAME = "pancake-kitchen-outcome-detector"
FORMAT_VERSION = 1


def software_versions(weka: bool = False) -> dict[str, str]:
    """Versions of the packages a model depends on (with ``weka``, python-weka-wrapper3's too: it
    bundles the Weka that trained the model's J48 detectors)."""
    out = {}
    names = ("pancake-kitchen", "numpy", "scikit-learn", "hmmlearn", "scipy")
    for name in names + (("python-weka-wrapper3",) if weka else ()):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def model_card(
    model: OutcomePredictor, dataset: str = "", metrics: dict | None = None, command: str = ""
) -> dict:
    """The model card of a fitted predictor (JSON data)."""
    sep = None if model.separability_ is None else model.separability_.scores.tolist()
    return {
        "format": {"name": FORMAT_NAME, "version": FORMAT_VERSION},
        "phase": model.phase_,
        "dataset": dataset,
        "training_episode_ids": list(model.train_ids_),
        "n_training_segments": len(model.train_ids_),
        "params": {k: list(v) if isinstance(v, tuple) else v for k, v in model.get_params().items()},
        "states": [state_key(s) for s in model.states_],
        "separability": sep,
        "detectors": [
            {"state": state_key(s), "kind": k, "accuracy": float(a)}
            for (s, k, _), a in zip(model.detectors_, model.acc_, strict=True)
        ],
        "time_prior": {
            "anchor": model.anchor_,
            "sigma_frames": float(model.sigma_),
            "threshold": float(model.threshold_),
        },
        "cv_balanced_accuracy": float(model.cv_balanced_accuracy_),
        "metrics": metrics or {},
        "software": software_versions(weka="j48" in model.detector_kinds),
        "created_at": datetime.now(UTC).isoformat(),
        "command": command,
    }


def save_model(model: OutcomePredictor, path: Path, card: dict) -> Path:
    """Write the fitted ``model`` and its ``card`` to ``path`` (an ``.npz`` file); returns the path."""
    spec = model.to_spec(card)
    arrays: dict[str, np.ndarray] = {
        "mean": spec.mean,
        "scale": spec.scale,
        "acc": np.asarray(spec.acc),
        "mu": np.asarray(spec.mu),
    }
    for i, ev in enumerate(spec.evaluators):
        for key, value in ev.to_arrays().items():
            arrays[f"det{i}.{key}"] = value
    if model.hmm_ is not None:
        for key in ("startprob_", "transmat_", "means_", "covars_"):
            arrays[f"hmm.{key.rstrip('_')}"] = getattr(model.hmm_, key)
    header = {
        "format": {"name": FORMAT_NAME, "version": FORMAT_VERSION},
        "phase": spec.phase,
        "rate_hz": spec.rate_hz,
        "window": spec.window,
        "polyorder": spec.polyorder,
        "kinds": list(spec.kinds),
        "states": [int(s) for s in spec.states],
        "sigma": spec.sigma,
        "threshold": spec.threshold,
        "vote": spec.vote,
        "time_prior": spec.time_prior,
        "elapsed_time": spec.elapsed_time,
    }
    arrays["spec.json"] = np.array(json.dumps(header))
    arrays["card.json"] = np.array(json.dumps(card, allow_nan=True))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def _evaluator(kind: str, arrays: dict[str, np.ndarray]) -> FastForest | FastGaussianNB:
    if kind in ("tree", "forest", "j48"):
        return FastForest.from_arrays(arrays)
    if kind == "nb":
        return FastGaussianNB.from_arrays(arrays)
    raise ValueError(f"unknown detector kind {kind!r} in the model file")


def load_detector(path: Path | str | None = None, segment: str = "flip") -> DetectorSpec:
    """Read a model file written by :func:`save_model` into a servable :class:`DetectorSpec`;
    without ``path``, the packaged default model of ``segment`` (:func:`default_model_path`).

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file of another format.
    """
    if path is None:
        path = default_model_path(segment)
        if path is None:
            raise FileNotFoundError(
                f"the package ships no default {segment} model ({packaged_model_file(segment)}); "
                "train one with: pancake train --dataset NAME --phase " + segment
            )
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such model file (make one with: pancake train --dataset NAME)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a model file ({exc})") from None
    try:
        header = json.loads(str(arrays["spec.json"]))
        card = json.loads(str(arrays["card.json"]))
    except (KeyError, json.JSONDecodeError):
        raise ValueError(f"{path}: an .npz archive, but not a pancake-kitchen model file") from None
    fmt = header.get("format", {})
    if fmt.get("name") != FORMAT_NAME or fmt.get("version") != FORMAT_VERSION:
        raise ValueError(f"{path}: model format {fmt} is not {FORMAT_NAME} v{FORMAT_VERSION}")
    evaluators = []
    for i, kind in enumerate(header["kinds"]):
        prefix = f"det{i}."
        evaluators.append(
            _evaluator(kind, {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)})
        )
    return DetectorSpec(
        phase=header["phase"],
        rate_hz=float(header["rate_hz"]),
        window=int(header["window"]),
        polyorder=int(header["polyorder"]),
        mean=arrays["mean"],
        scale=arrays["scale"],
        evaluators=evaluators,
        kinds=list(header["kinds"]),
        states=list(header["states"]),
        acc=arrays["acc"],
        mu=arrays["mu"],
        sigma=float(header["sigma"]),
        threshold=float(header["threshold"]),
        vote=header["vote"],
        time_prior=bool(header["time_prior"]),
        card=card,
        elapsed_time=bool(header.get("elapsed_time", False)),
    )


def load_model_card(path: Path) -> dict:
    """The model card of a model file (see :func:`model_card`)."""
    return load_detector(path).card

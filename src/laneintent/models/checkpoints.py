"""Model artifacts that load without executing code: no pickle anywhere.

Autoencoder checkpoint (``shared`` placement)
    One safetensors file: the autoencoder's weights (``model.*``), the z-score statistics
    (``scaler.mean``, ``scaler.scale``) and, in the file's JSON metadata, the architecture
    (:class:`~laneintent.config.AutoencoderConfig`), optionally the training history and a
    format tag. Self-describing: :func:`load_autoencoder` needs nothing else.
Ensemble directory
    ``ensemble.skops`` (the fitted :class:`~laneintent.models.ensemble.MultiClassBalancingEnsemble`
    in skops' format: a zip of JSON and ``.npy`` arrays) and ``ensemble.json``, a manifest
    with the classes, bag sizes, library versions and the file's SHA-256. Loading accepts
    only the types in :data:`TRUSTED_TYPES` (plus any passed explicitly): a file naming
    another type is refused before anything in it is built.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import struct
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import safetensors
import safetensors.torch
import sklearn
import skops
import skops.io
import torch

from laneintent.artifacts import atomic_path, write_json
from laneintent.config import AutoencoderConfig, parse_section
from laneintent.errors import ConfigError, DataError
from laneintent.models.autoencoder import LSTMAutoencoder
from laneintent.models.ensemble import MultiClassBalancingEnsemble
from laneintent.models.training import TrainingHistory, ZScoreScaler

AUTOENCODER_FORMAT = "laneintent-autoencoder"
ENSEMBLE_FORMAT = "laneintent-mcbe"
FORMAT_VERSION = 1
AUTOENCODER_FILE = "autoencoder.safetensors"
"""File name of the shared autoencoder checkpoint in a `models/ae` directory."""
ENSEMBLE_FILE = "ensemble.skops"
MANIFEST_FILE = "ensemble.json"

TRUSTED_TYPES: tuple[str, ...] = (
    "laneintent.models.ensemble.MultiClassBalancingEnsemble",
    "laneintent.models.svm.CalibratedSVM",
    "laneintent.models.svm.PrimalLinearSVC",
    "laneintent.models.encoder.SequenceEncoder",
    "sklearn.calibration.CalibratedClassifierCV",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "sklearn.model_selection._split.StratifiedKFold",
    "sklearn.pipeline.Pipeline",
    "sklearn.svm._classes.SVC",
)
"""Types an ensemble file may contain (besides the builtins and numpy types skops trusts)."""


# ---------------------------------------------------------------------------------------------
# autoencoder checkpoint


def save_autoencoder(
    path: str | Path,
    model: LSTMAutoencoder,
    scaler: ZScoreScaler,
    history: TrainingHistory | None = None,
) -> None:
    """Write ``model`` + ``scaler`` (+ ``history``) to one safetensors file, atomically."""
    if scaler.n_features != model.config.n_features:
        raise ValueError(f"scaler has {scaler.n_features} features, the model "
                         f"{model.config.n_features}")
    tensors = {
        f"model.{name}": tensor.detach().cpu().contiguous()
        for name, tensor in model.state_dict().items()
    }
    tensors["scaler.mean"] = torch.from_numpy(scaler.mean.copy())
    tensors["scaler.scale"] = torch.from_numpy(scaler.scale.copy())
    metadata = {
        "format": AUTOENCODER_FORMAT,
        "format_version": str(FORMAT_VERSION),
        "config": json.dumps(dataclasses.asdict(model.config), sort_keys=True),
        "torch_version": torch.__version__,
    }
    if history is not None:
        # The wall time would make every run's file (and DVC hash) different.
        record = {key: value for key, value in history.to_dict().items() if key != "seconds"}
        metadata["history"] = json.dumps(record, sort_keys=True)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(_canonical_safetensors(tensors, metadata))


def _canonical_safetensors(tensors: dict[str, torch.Tensor], metadata: dict[str, str]) -> bytes:
    """safetensors bytes with the JSON header's keys sorted.

    safetensors writes the metadata in hash-map order, which changes from process to process,
    so the same weights would get a different file (and DVC hash) on every run. The data block
    and its offsets are untouched; the header is re-serialised compactly and padded with spaces
    to 8 bytes, as the format prescribes.
    """
    blob = safetensors.torch.save(tensors, metadata=metadata)
    (header_size,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8:8 + header_size])
    text = json.dumps(header, sort_keys=True, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + blob[8 + header_size:]


def load_autoencoder(
    path: str | Path,
) -> tuple[LSTMAutoencoder, ZScoreScaler, TrainingHistory | None]:
    """Read a :func:`save_autoencoder` file: ``(model in eval mode on CPU, scaler, history)``.

    A file that is not such a checkpoint is a :class:`~laneintent.errors.DataError` naming it.
    """
    path = Path(path)
    try:
        with safetensors.safe_open(str(path), framework="pt") as handle:
            metadata = handle.metadata() or {}
            tensors = {name: handle.get_tensor(name) for name in handle.keys()}  # noqa: SIM118
    except FileNotFoundError:
        raise DataError("autoencoder checkpoint not found", path=path) from None
    except (OSError, safetensors.SafetensorError) as exc:
        raise DataError(f"not a safetensors file: {exc}", path=path) from None
    if metadata.get("format") != AUTOENCODER_FORMAT:
        raise DataError(f"not a laneintent autoencoder checkpoint (format "
                        f"{metadata.get('format')!r})", path=path)
    if metadata.get("format_version") != str(FORMAT_VERSION):
        raise DataError(f"unsupported checkpoint version {metadata.get('format_version')!r} "
                        f"(this laneintent reads {FORMAT_VERSION})", path=path)
    try:
        config = parse_section(AutoencoderConfig, json.loads(metadata["config"]), "config")
    except (KeyError, json.JSONDecodeError, ConfigError) as exc:
        raise DataError(f"bad architecture metadata: {exc}", path=path) from None
    model = LSTMAutoencoder(config)
    weights = {name[len("model."):]: t for name, t in tensors.items()
               if name.startswith("model.")}
    try:
        model.load_state_dict(weights, strict=True)
        scaler = ZScoreScaler(mean=tensors["scaler.mean"].numpy(),
                              scale=tensors["scaler.scale"].numpy())
    except (KeyError, RuntimeError, ValueError) as exc:
        first_line = str(exc).strip().splitlines()[0]
        raise DataError(f"weights do not match the architecture: {first_line}",
                        path=path) from None
    history = (TrainingHistory.from_dict(json.loads(metadata["history"]))
               if "history" in metadata else None)
    return model.eval(), scaler, history


# ---------------------------------------------------------------------------------------------
# ensemble


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_ensemble(directory: str | Path, ensemble: MultiClassBalancingEnsemble) -> None:
    """Write a fitted ensemble to ``directory`` (``ensemble.skops`` + ``ensemble.json``).

    Both files are written atomically, the manifest last; it records the archive's SHA-256,
    so a crash between the two is detected at load time instead of mixing two versions.
    """
    if not hasattr(ensemble, "estimators_"):
        raise ValueError("save_ensemble needs a fitted ensemble")
    directory = Path(directory)
    archive = directory / ENSEMBLE_FILE
    with atomic_path(archive) as tmp:
        Path(tmp).write_bytes(_canonical_skops(skops.io.dumps(ensemble)))
    untrusted = sorted(skops.io.get_untrusted_types(file=archive))
    # Recorded, not refused: load_ensemble accepts these only when passed as `trusted=`.
    unknown = sorted(set(untrusted) - set(TRUSTED_TYPES))
    manifest = {
        "format": ENSEMBLE_FORMAT,
        "format_version": FORMAT_VERSION,
        "archive": ENSEMBLE_FILE,
        "archive_sha256": _sha256(archive),
        "classes": np.asarray(ensemble.classes_).tolist(),
        "n_estimators": len(ensemble.estimators_),
        "majority_class": np.asarray(ensemble.majority_class_).tolist(),
        "class_counts": ensemble.class_counts_.tolist(),
        "n_majority_per_bag": int(ensemble.n_majority_per_bag_),
        "bag_sizes": [len(bag) for bag in ensemble.bags_],
        "n_features_in": int(ensemble.n_features_in_),
        "types": untrusted,
        "types_outside_default_trust": unknown,
        "versions": {"sklearn": sklearn.__version__, "skops": skops.__version__,
                     "torch": torch.__version__},
    }
    write_json(manifest, directory / MANIFEST_FILE)


def _canonical_skops(archive: bytes) -> bytes:
    """A skops archive rewritten so that the same ensemble always gives the same bytes.

    skops names nodes and array files after ``id()`` of the objects (memory addresses) and
    stamps zip entries with the current time, so every run would write a different file (and
    DVC hash). Here the ids become 1, 2, ... in schema order (a bijection, so shared references
    stay shared), array files are renamed to match, and every entry gets a fixed timestamp.
    """
    with zipfile.ZipFile(io.BytesIO(archive)) as source:
        schema = json.loads(source.read("schema.json"))
        new_ids: dict[int, int] = {}
        renamed: dict[str, str] = {}

        def renumber(node: Any) -> None:
            if isinstance(node, dict):
                if "__id__" in node:
                    node["__id__"] = new_ids.setdefault(node["__id__"], len(new_ids) + 1)
                    if isinstance(node.get("file"), str):
                        suffix = node["file"][node["file"].find("."):]
                        renamed[node["file"]] = f"{node['__id__']}{suffix}"
                        node["file"] = renamed[node["file"]]
                for value in node.values():
                    renumber(value)
            elif isinstance(node, list):
                for value in node:
                    renumber(value)

        renumber(schema)
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as target:
            for info in sorted(source.infolist(), key=lambda i: renamed.get(i.filename,
                                                                            i.filename)):
                name = renamed.get(info.filename, info.filename)
                data = (json.dumps(schema, indent=2).encode() if name == "schema.json"
                        else source.read(info.filename))
                entry = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                entry.compress_type = info.compress_type
                target.writestr(entry, data)
    return out.getvalue()


def load_ensemble(
    directory: str | Path, *, trusted: Iterable[str] = ()
) -> MultiClassBalancingEnsemble:
    """Read a :func:`save_ensemble` directory.

    Parameters
    ----------
    directory
        Holds ``ensemble.skops`` and ``ensemble.json``.
    trusted
        Fully qualified type names to accept besides :data:`TRUSTED_TYPES` (e.g. a base
        estimator of your own). The list is never read from the file itself.
    """
    directory = Path(directory)
    manifest_path = directory / MANIFEST_FILE
    archive = directory / ENSEMBLE_FILE
    try:
        manifest: dict[str, Any] = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise DataError("ensemble manifest not found", path=manifest_path) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"not valid JSON: {exc}", path=manifest_path) from None
    if manifest.get("format") != ENSEMBLE_FORMAT:
        raise DataError(f"not a laneintent ensemble manifest (format "
                        f"{manifest.get('format')!r})", path=manifest_path)
    if manifest.get("format_version") != FORMAT_VERSION:
        raise DataError(f"unsupported ensemble version {manifest.get('format_version')!r} "
                        f"(this laneintent reads {FORMAT_VERSION})", path=manifest_path)
    if not archive.exists():
        raise DataError("ensemble archive not found", path=archive)
    if _sha256(archive) != manifest.get("archive_sha256"):
        raise DataError("archive does not match its manifest (SHA-256 differs): "
                        "an interrupted or mixed save", path=archive)
    allowed = set(TRUSTED_TYPES) | set(trusted)
    found = skops.io.get_untrusted_types(file=archive)
    refused = sorted(set(found) - allowed)
    if refused:
        raise DataError(f"refusing to load untrusted type {refused[0]!r} "
                        f"(pass trusted=[...] to accept it)", path=archive)
    ensemble = skops.io.load(archive, trusted=sorted(found))
    if not isinstance(ensemble, MultiClassBalancingEnsemble):
        raise DataError(f"archive holds a {type(ensemble).__name__}, not an ensemble",
                        path=archive)
    return ensemble

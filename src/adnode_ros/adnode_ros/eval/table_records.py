"""The tables' raw records: the checkpoint and protocol digests an episode is keyed on, the
episode key, the append-only raw store (``<out>/raw/<table>/<model>.jsonl``) that ``resume``
reads, and a job (one scenario × model row to run) with its trajectory files."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.dynamics import decoding_digest, read_config
from adnode_ros.dynamics.checkpoint import CONFIG_FILE, WEIGHTS_FILE
from adnode_ros.eval.episode import quick_settings
from adnode_ros.eval.online import (
    BASE_KIND,
    ONLINE_KINDS,
    OnlineProtocol,
)
from adnode_ros.eval.scenario import Scenario
from adnode_ros.eval.table_specs import ORACLE_VERSION
from adnode_ros.robots.quadrotor import QuadrotorParams
from adnode_ros.sim.quadrotor_torch import ORACLE_KIND

#: A checkpoint's files, sent with a Ray task.
CHECKPOINT_FILES = (WEIGHTS_FILE, CONFIG_FILE)


def resolve_checkpoint(models_root: str | Path, robot: str, kind: str) -> Path:
    """``<root>/<robot>/<kind>`` or ``<root>/<kind>``, whichever holds a checkpoint."""
    root = Path(models_root)
    for candidate in (root / robot / kind, root / kind):
        if (candidate / "config.json").exists():
            return candidate
    raise FileNotFoundError(f"no {robot} checkpoint {kind!r} under {root} (looked in "
                            f"{root / robot / kind} and {root / kind})")


def checkpoint_digest(path: Path) -> str:
    """First 16 hex digits of the SHA-256 of the checkpoint's weights file and, unless the
    latent decoding is ``raw`` (keys recorded before the decoding existed stay valid), of its
    decoding and latent support (:func:`~adnode_ros.dynamics.decoding_digest`)."""
    h = hashlib.sha256((path / "model.pt").read_bytes())
    h.update(decoding_digest(read_config(path)).encode())
    return h.hexdigest()[:16]


def oracle_digest() -> str:
    """The oracle's stand-in for a checkpoint digest: its version and the sim's parameters."""
    text = f"{ORACLE_KIND}:{ORACLE_VERSION}:{QuadrotorParams()!r}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def row_digests(models_root: str | Path, robot: str, kind: str, protocol: OnlineProtocol
                ) -> tuple[Path | None, str, str]:
    """(checkpoint folder, episode-key digest, checkpoint digest) of a row: a checkpoint kind,
    the oracle (no checkpoint) or an online row (the base checkpoint; its key adds the digest
    of what its form runs of the protocol)."""
    if kind == ORACLE_KIND:
        if robot != "quadrotor":
            raise ValueError(f"the oracle row exists for the quadrotor only, not {robot}")
        return None, oracle_digest(), ""
    path = resolve_checkpoint(models_root, robot, BASE_KIND if kind in ONLINE_KINDS else kind)
    digest = checkpoint_digest(path)
    key = f"{digest}+{protocol.digest(ONLINE_KINDS[kind])}" if kind in ONLINE_KINDS else digest
    return path, key, digest


class RawStore:
    """``<dir>/<model>.jsonl``: one JSON record per episode, appended as episodes finish."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory

    def path(self, model: str) -> Path:
        return self.directory / f"{model}.jsonl"

    def load(self, model: str) -> list[dict[str, Any]]:
        """Every record of ``model``, oldest first (a torn last line is skipped)."""
        path = self.path(model)
        if not path.exists():
            return []
        records = []
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return records

    def reset(self, model: str) -> None:
        """Start ``model``'s file afresh (a run without ``resume``)."""
        self.path(model).unlink(missing_ok=True)

    def drop(self, model: str, scenarios: set[str]) -> None:
        """Remove ``model``'s records of ``scenarios`` (a run without ``resume`` of some of a
        file's scenarios), keeping the others (a torn line too) as they are; the file is
        replaced at once (written beside it, then renamed)."""
        path = self.path(model)
        if not path.exists():
            return
        kept = []
        for line in path.read_text().splitlines():
            try:
                if json.loads(line).get("scenario") in scenarios:
                    continue
            except json.JSONDecodeError:
                pass
            kept.append(line + "\n")
        tmp = path.with_suffix(".jsonl.tmp")
        tmp.write_text("".join(kept))
        os.replace(tmp, path)

    def append(self, model: str, record: dict[str, Any]) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        with self.path(model).open("a") as f:
            f.write(json.dumps(record, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


#: The record fields of :func:`settings_key`, in order.
SETTINGS_KEY = ("scenario", "seed", "step_limit", "num_samples", "checkpoint")


def settings_key(record: dict[str, Any]) -> tuple:
    """What makes two records the same episode of the same settings: (scenario, seed, step
    limit, sample count, checkpoint digest)."""
    return tuple(record[name] for name in SETTINGS_KEY)


def episode_key(record: dict[str, Any]) -> tuple:
    """What makes two records the same run of an episode: :func:`settings_key` plus the batch
    size and torch thread count it ran under (records before batching: batch 1; before the
    thread count was recorded: None), so ``resume`` re-runs episodes of another batch or
    thread count."""
    return (*settings_key(record), record.get("batch", 1), record.get("threads"))


# -- running ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Job:
    """One (scenario, model) pair with the seeds, step limit and settings it runs under;
    ``batch``: episodes run together (1 for the rows that run serially: the oracle, the online
    rows)."""

    scenario: Scenario
    model: str
    seeds: tuple[int, ...]
    step_limit: int
    num_samples: int
    batch: int = 1

    def key(self, seed: int, digest: str, threads: int) -> tuple:
        """The :func:`episode_key` of this job's episode ``seed``."""
        return (self.scenario.name, seed, self.step_limit, self.num_samples, digest,
                self.batch, threads)

    @property
    def settings(self) -> MPPISettings:
        """The planner settings (the scenario's with at most ``num_samples`` samples)."""
        return quick_settings(self.scenario.settings, self.num_samples)


def trajectory_file(raw_dir: Path, scenario: str, model: str, seed: int) -> Path:
    return raw_dir / "trajectories" / scenario / f"{model}_seed{seed}.npz"

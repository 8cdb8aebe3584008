"""Ray tasks for sweeps (docs/architecture.md, "Scale-out uses existing engines"), the ground
floor.

    for index, result in map_unordered(train_one, variants, address="10.0.0.1:6379"):
        write(variants[index], result)    # the driver is the only writer of results

:func:`map_unordered` runs a module-level function over items as Ray tasks on a local Ray
(``address=None``) or on a running cluster (``ray start --head`` / ``ray start --address``) and
yields each result as its task finishes. Ray retries a task whose worker process died; a Python
error in the task is not retried and raises :class:`TaskFailed`. Nothing imports or starts Ray
until :func:`map_unordered` runs, so the rest of the package works without it.
"""

from __future__ import annotations

import importlib.util
import logging
import re
import socket
from collections.abc import Callable, Iterable, Iterator
from typing import Any

#: Seconds to wait for a cluster's head (its GCS port) to accept a connection.
CONNECT_TIMEOUT_S = 10.0
#: Object store of a local Ray started here, bytes (results are small records).
LOCAL_OBJECT_STORE_BYTES = 100_000_000
#: Characters of an item's repr in error messages.
ITEM_REPR_CHARS = 120
#: Terminal colour codes in Ray's error texts.
ANSI_COLOUR = re.compile(r"\x1b\[[0-9;]*m")


class TaskFailed(RuntimeError):
    """A task failed after its retries; the message names the item and holds the remote
    traceback. ``index`` and ``item`` say which, ``cause`` is the task's own exception (None
    when its worker died every time)."""

    def __init__(self, message: str, index: int, item: Any,
                 cause: BaseException | None = None) -> None:
        super().__init__(message)
        self.index, self.item, self.cause = index, item, cause


def ray_missing() -> str | None:
    """Why Ray cannot be used here (not installed), or None. Does not import Ray."""
    if importlib.util.find_spec("ray") is None:
        return "Ray is not installed (pip install ray==2.61.0, see requirements.txt)"
    return None


def _item_text(item: Any) -> str:
    text = repr(item)
    return text if len(text) <= ITEM_REPR_CHARS else text[:ITEM_REPR_CHARS - 3] + "..."


def _check_reachable(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """A RuntimeError, within ``timeout_s``, when nothing listens at ``address`` (HOST:PORT)."""
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as err:
        raise RuntimeError(f"cannot reach the Ray head at {address} within {timeout_s:g} s: "
                           f"{err}") from None


def _start(address: str | None) -> None:
    """ray.init: a fresh local instance (``None``) or a connection to ``address``, quiet."""
    import ray

    if address is None:
        ray.init(address="local", log_to_driver=False, include_dashboard=False,
                 object_store_memory=LOCAL_OBJECT_STORE_BYTES, logging_level=logging.WARNING)
        return
    if address != "auto":
        _check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except (ConnectionError, TimeoutError) as err:
        raise RuntimeError(f"cannot connect to the Ray cluster at {address}: {err}") from None


def map_unordered(fn: Callable[[Any], Any], items: Iterable[Any], address: str | None = None,
                  *, max_retries: int = 3, num_cpus: float = 1.0, desc: str = ""
                  ) -> Iterator[tuple[int, Any]]:
    """Run ``fn(item)`` for every item as Ray tasks; yield ``(index into items, result)`` as
    each task finishes (one at a time, so the caller can write each result at once).

    ``fn`` is a module-level function the workers can import (the same package / PYTHONPATH on
    every node); items and results are picklable. Ray is initialised here when it is not yet:
    ``address`` None starts a local Ray on this machine (quiet, a small object store), a
    ``HOST:PORT`` (or ``"auto"``) connects to a running cluster, with a clear error when it
    cannot be reached (within :data:`CONNECT_TIMEOUT_S`). Each task asks for ``num_cpus``
    CPUs; a task whose worker process dies is retried up to ``max_retries`` times by Ray, a
    Python error in it is not retried and raises :class:`TaskFailed` naming the item and
    carrying the remote traceback. ``desc`` labels a progress bar (stderr; none when empty)
    and the errors. The tasks still running are cancelled when the caller stops iterating or
    an error is raised; Ray is shut down at the end only when this call started it. Bad
    arguments raise ValueError at the call, before any task starts; no items, no Ray.
    """
    if not callable(fn):
        raise ValueError(f"fn must be a function, got {type(fn).__name__}")
    qualname = getattr(fn, "__qualname__", "")
    if "<" in qualname or qualname != getattr(fn, "__name__", None):
        raise ValueError(f"fn must be a module-level function the workers can import, got "
                         f"{qualname or fn!r}")
    if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
        raise ValueError(f"max_retries must be an int >= 0, got {max_retries!r}")
    if isinstance(num_cpus, bool) or not isinstance(num_cpus, (int, float)) \
            or not num_cpus > 0:
        raise ValueError(f"num_cpus must be a number > 0, got {num_cpus!r}")
    if address is not None:
        address = _checked_address(address)
    items = list(items)
    if not items:
        return iter(())
    missing = ray_missing()
    if missing:
        raise RuntimeError(missing)
    return _run(fn, items, address, max_retries, num_cpus, desc)


def _checked_address(address: object) -> str:
    """``address`` stripped when it is ``"auto"`` or HOST:PORT, else a ValueError."""
    text = address.strip() if isinstance(address, str) else ""
    host, sep, port = text.rpartition(":")
    if text != "auto" and not (sep and host and port.isdigit() and 0 < int(port) < 65536):
        raise ValueError(f"Ray address {address!r}: expected HOST:PORT (the head's "
                         f"`ray start --head --port` address) or 'auto'; None for a local Ray")
    return text


def _run(fn: Callable[[Any], Any], items: list[Any], address: str | None, max_retries: int,
         num_cpus: float, desc: str) -> Iterator[tuple[int, Any]]:
    import ray
    from tqdm import tqdm

    started = not ray.is_initialized()
    if started:
        _start(address)
    label = desc or fn.__name__
    pending: dict[Any, int] = {}
    try:
        task = ray.remote(fn).options(max_retries=max_retries, retry_exceptions=False,
                                      num_cpus=num_cpus)
        pending = {task.remote(item): i for i, item in enumerate(items)}
        with tqdm(total=len(items), desc=desc, disable=not desc) as bar:
            while pending:
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as err:
                    cause = err.cause if isinstance(err, ray.exceptions.RayTaskError) \
                        else None
                    text = ANSI_COLOUR.sub("", str(err))
                    raise TaskFailed(f"{label}: item {index} ({_item_text(items[index])}) "
                                     f"failed: {text}", index, items[index],
                                     cause if isinstance(cause, BaseException) else None
                                     ) from None
                bar.update(1)
                yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()

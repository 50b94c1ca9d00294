"""Where independent chunks of work run: here, in forked local processes, or on Dask.

``map_chunks(fn, obj, chunks, workers, scheduler)`` calls ``fn(obj, chunk)`` for every chunk and
yields the results as they finish (in any order — callers merge them order-independently, so the
answer never depends on where or in which order chunks ran).

* ``scheduler=None, workers=1`` — in this process, in order.
* ``scheduler=None, workers=N`` — N forked processes of this machine (``obj`` is inherited, not
  sent).
* ``scheduler="local"`` — a Dask ``LocalCluster`` of ``workers`` processes started for the call.
* ``scheduler="tcp://host:port"`` (or any address a Dask ``Client`` accepts) — an existing Dask
  cluster.  ``obj`` is sent once to every worker (``scatter(broadcast=True)``); every worker must
  run the same gclosure code, which is checked first.

Dask is an optional dependency (``pip install "gclosure[dask]"``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .errors import ClusterError

__all__ = ["map_chunks", "split"]

CONNECT_TIMEOUT_S = 15


def split(items: Sequence[int], n: int) -> list[list[int]]:
    """``items`` dealt round-robin into at most ``n`` non-empty chunks (neighbouring items, which
    tend to cost alike, land in different chunks)."""
    n = max(1, min(n, len(items)))
    return [list(items[i::n]) for i in range(n) if items[i::n]]


def map_chunks(fn: Callable[[Any, list[int]], Any], obj: Any, chunks: list[list[int]],
               workers: int = 1, scheduler: str | None = None) -> Iterator[Any]:
    if scheduler is not None:
        yield from _dask(fn, obj, chunks, workers, scheduler)
    elif workers <= 1 or len(chunks) <= 1:
        for ch in chunks:
            yield fn(obj, ch)
    else:
        yield from _fork(fn, obj, chunks, workers)


# ------------------------------------------------------------------------- local processes
_SHARED: tuple[Callable, Any] | None = None


def _call_shared(chunk: list[int]) -> Any:
    assert _SHARED is not None
    fn, obj = _SHARED
    return fn(obj, chunk)


def _fork(fn: Callable, obj: Any, chunks: list[list[int]], workers: int) -> Iterator[Any]:
    import multiprocessing as mp

    global _SHARED
    _SHARED = (fn, obj)
    try:
        with mp.get_context("fork").Pool(workers) as pool:
            yield from pool.imap_unordered(_call_shared, chunks)
    finally:
        _SHARED = None


# ------------------------------------------------------------------------- Dask
def _fingerprint() -> str:
    from .checkpoint import code_fingerprint

    return code_fingerprint()


def _dask(fn: Callable, obj: Any, chunks: list[list[int]], workers: int,
          scheduler: str) -> Iterator[Any]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ClusterError("--scheduler needs Dask: pip install 'gclosure[dask]' "
                           "(or 'dask[distributed]')") from None
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise ClusterError(f"--scheduler {scheduler}: cannot connect ({msg})") from None
        try:
            yield from _on_client(client, fn, obj, chunks, scheduler, as_completed)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _on_client(client: Any, fn: Callable, obj: Any, chunks: list[list[int]], scheduler: str,
               as_completed: Any) -> Iterator[Any]:
    mine = _fingerprint()
    theirs = client.run(_fingerprint)
    if not theirs:
        raise ClusterError(f"--scheduler {scheduler}: the cluster has no workers")
    bad = sorted(w for w, fp in theirs.items() if fp != mine)
    if bad:
        raise ClusterError(f"--scheduler {scheduler}: worker {bad[0]} runs other gclosure code "
                           f"than this client ({len(bad)} of {len(theirs)} workers); install the "
                           "same version on every worker")
    shared = client.scatter(obj, broadcast=True)
    futures = [client.submit(fn, shared, ch, pure=False) for ch in chunks]
    try:
        for f in as_completed(futures):
            yield f.result()
    finally:
        for f in futures:
            f.cancel()

"""Where a sweep's chunks run: ``local_backend`` (the parallel numba batch in this process)
or ``dask_backend`` (Dask tasks, on a LocalCluster or a running scheduler). Both yield
(chunk index, rows) and give the same rows bit for bit, since a run depends only on
(spec, run index)."""

from __future__ import annotations

import logging
import os
from concurrent.futures import ThreadPoolExecutor

from ..errors import ConfigError, Heli3dofError
from .chunk import execute_chunk, prepare_chunk, run_chunk
from .spec import SweepSpec


def local_backend(spec: SweepSpec, todo, workers: int | None = None):
    """Chunks in this process: the parallel batch engine on ``workers`` threads (all cores).

    The next chunk is drawn and built in a helper thread while the engine runs the current
    one (the compiled batch releases the GIL), so that Python work overlaps the engine's."""
    import numba

    before = numba.get_num_threads()
    if workers is not None:
        most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # numba sets it at import
        if not 1 <= workers <= most:
            raise ConfigError(
                f"--workers must be in 1..{most} for the local backend, got {workers}"
            )
        numba.set_num_threads(workers)
    todo = list(todo)
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="heli3dof-sweep-prepare")
    try:
        if todo:
            nxt = pool.submit(prepare_chunk, spec, *todo[0][1:])
        for i, (k, _, _) in enumerate(todo):
            prepared = nxt.result()
            if i + 1 < len(todo):
                nxt = pool.submit(prepare_chunk, spec, *todo[i + 1][1:])
            yield k, execute_chunk(prepared, parallel=True)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        numba.set_num_threads(before)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise Heli3dofError(
            "the Dask backend needs dask.distributed: pip install 'heli3dof[dask]'"
        ) from None
    return distributed


CONNECT_TIMEOUT = "10s"  # how long to wait for a remote scheduler


def dask_client(address: str, workers: int | None = None):
    """(client, cluster or None): a LocalCluster for ``"local"``, else the scheduler at
    ``address`` (e.g. ``tcp://host:8786``)."""
    distributed = _distributed()
    if address == "local":
        cluster = distributed.LocalCluster(
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            dashboard_address=None, silence_logs=logging.ERROR,
        )  # fmt: skip
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(address, timeout=CONNECT_TIMEOUT), None
    except (OSError, TimeoutError, ValueError) as exc:
        raise Heli3dofError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None


def dask_backend(spec: SweepSpec, todo, address: str = "local", workers=None, client=None):
    """Chunks as Dask tasks (serial batch engine per task: one core per worker thread).

    Tasks are pure and keyed by (spec hash, chunk); the scheduler reruns a task whose worker
    died (up to ``distributed.scheduler.allowed-failures`` times) and ``retries`` covers
    errors raised in a task."""
    distributed = _distributed()
    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(address, workers)
    try:
        digest = spec.digest()[:16]
        futures = {
            client.submit(run_chunk, spec, a, b, False, key=f"heli3dof-sweep-{digest}-{k:06d}",
                          retries=2, pure=False): k
            for k, a, b in todo
        }  # fmt: skip
        for fut in distributed.as_completed(list(futures)):
            k = futures[fut]
            yield k, fut.result()
            fut.release()
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()

"""A batch's chunks on threads.

The compiled batches (``lanes.batch_for``, ``kernels.batch_for``) run chunk c of C (runs c,
c + C, …) with the GIL released; ``run_chunks`` deals the chunks to a pool of
``numba.get_num_threads()`` threads, which take the next chunk as they finish one. The
threads run the serial kernel itself, so one compile serves the serial and the threaded
batch (numba's ``parallel=True`` compiled a parallel wrapper of its own: about 9 s more for
a cold batch). A run's result does not depend on its chunk, so neither do the results on
the threads (``tests/test_lanes.py``).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba

from .kernels import _batch_results

#: Chunks per thread: a thread whose chunk ends early (runs lost early) takes another one.
CHUNKS_PER_THREAD = 4


def run_chunks(batch, N: int, per_chunk: int, args: tuple, parallel: bool):
    """(status (N,), samples (N,), metrics (N, M)) of the N runs of ``batch`` called as
    ``batch(chunk, chunks, *args, status, samples, metrics)``: in one chunk, or if
    ``parallel`` in chunks of at least ``per_chunk`` runs on numba's threads."""
    results = _batch_results(N)
    threads = numba.get_num_threads() if parallel else 1
    chunks = max(1, min(-(-N // per_chunk), CHUNKS_PER_THREAD * threads)) if threads > 1 else 1
    if chunks == 1:
        batch(0, 1, *args, *results)
        return results
    if hasattr(batch, "compile"):  # (not with NUMBA_DISABLE_JIT=1) compiled or loaded here, in
        # the caller's thread, where a Ctrl-C interrupts a compile at once
        batch.compile(tuple(numba.typeof(a) for a in (0, chunks, *args, *results)))
    with ThreadPoolExecutor(min(threads, chunks), thread_name_prefix="heli3dof-batch") as pool:
        for done in [pool.submit(batch, c, chunks, *args, *results) for c in range(chunks)]:
            done.result()
    return results

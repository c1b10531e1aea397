"""heli3dof: simulation and adaptive control of the 3-DOF laboratory helicopter."""

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

__version__ = "0.1.0"


def _key_numba_cache_by_source() -> None:
    """Keep numba's on-disk cache per version of this package's source.

    numba invalidates a cached function only when its own file changes, not when a compiled
    function it calls (in another file) does; a stale kernel would then run silently. Unless
    the user chose NUMBA_CACHE_DIR, the cache lives in a folder named by a fingerprint of
    every source file (path, size, mtime), so any edit starts a fresh cache.
    """
    import numba

    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        st = path.stat()
        digest.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    base = root / "__pycache__" if os.access(root, os.W_OK) else Path(tempfile.gettempdir())
    current = base / f"heli3dof-numba-{digest.hexdigest()[:16]}"
    if not current.exists():  # a new source version: drop the caches of earlier ones
        for stale in base.glob("heli3dof-numba-*"):
            shutil.rmtree(stale, ignore_errors=True)
    numba.config.CACHE_DIR = str(current)


_key_numba_cache_by_source()

"""numba's ``njit`` and ``prange`` for heli3dof's kernels, with an on-disk cache keyed by the
contents of the compiled code.

numba invalidates a cached function only when its own file changes, not when a compiled
function it calls (in another file) does; a stale kernel would then run silently. So heli3dof's
functions are cached in a folder named by a digest of the *compiled modules*: every module
that defines compiled code, and the modules those import at their top level, transitively
(their constants are frozen into the kernels). An edit anywhere else (``report/``, ``cli.py``,
a study, a docstring outside those modules) recompiles nothing; an edit to one of them starts a
fresh folder. The folder lives in a user cache (``HELI3DOF_CACHE_DIR``, else
``$XDG_CACHE_HOME/heli3dof``, else ``~/.cache/heli3dof``), outside the installed package, so a
reinstall of the same source, another checkout of it or a switch back to a branch finds its
kernels again; ``prune_stale_caches`` (called by the engine before its first run) keeps the
``KEEP`` most recently used folders. Setting ``NUMBA_CACHE_DIR`` turns all this off: numba's
own folder is used as given.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numba
from numba import njit, prange
from numba.core import caching
from numba.core.registry import CPUDispatcher

_ROOT = Path(__file__).resolve().parent
_PRUNED = False
#: How many cache folders (source versions of the compiled modules) are kept, and how long
#: [s] a folder used by any process is kept whatever their number (a process of another
#: checkout may still be compiling into it).
KEEP, RECENT = 8, 3600.0
_COMPILED = re.compile(r"@njit|njit\(|@inline_njit|@overload|register_jitable|prange\(")


def _module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


_IMPORT = re.compile(r"^from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)


def _top_level_imports(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """The modules of ``modules`` that ``path`` imports at its top level (``from … import``
    at column 0; package ``__init__`` files excluded: they re-export, they hold no kernel
    constants)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for dots, module, names in _IMPORT.findall(path.read_text()):
        if dots:
            base = package.split(".") if package else []
            target = ".".join([*base[: len(base) - len(dots) + 1], *([module] if module else [])])
        else:
            target = module.removeprefix("heli3dof").lstrip(".")
        words = re.findall(r"\w+", names.split("#")[0] if "(" not in names else names)
        candidates = [target, *(f"{target}.{w}".lstrip(".") for w in words)]
        found.update(c for c in candidates if c in modules and modules[c].name != "__init__.py")
    return found


def compiled_modules(root: Path = _ROOT) -> list[Path]:
    """The source files whose contents key the kernel cache: those that define compiled code
    (``njit``, ``overload``, ``prange``) and, transitively, what they import at top level."""
    modules = {_module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    jit = root / "jit.py"
    todo = [n for n, p in modules.items() if p != jit and _COMPILED.search(p.read_text())]
    keyed: set[str] = set()
    while todo:
        name = todo.pop()
        if name not in keyed:
            keyed.add(name)
            todo.extend(_top_level_imports(modules[name], name, modules) - keyed)
    return sorted(modules[n] for n in keyed)


def cache_key(root: Path = _ROOT) -> str:
    """Digest of the compiled modules' paths and contents and of numba's version."""
    digest = hashlib.sha256(numba.__version__.encode())
    for path in compiled_modules(root):
        digest.update(f"{path.relative_to(root).as_posix()}\0".encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()[:16]


def _cache_base() -> Path:
    chosen = os.environ.get("HELI3DOF_CACHE_DIR")
    if chosen:
        return Path(chosen)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    with contextlib.suppress(OSError):
        (base / "heli3dof").mkdir(parents=True, exist_ok=True)
        if os.access(base / "heli3dof", os.W_OK):
            return base / "heli3dof"
    return Path(tempfile.gettempdir()) / f"heli3dof-{os.getuid() if hasattr(os, 'getuid') else 0}"


@functools.cache
def cache_folder() -> Path:
    """The folder of this source version's kernels (``numba-<cache_key>`` in the cache)."""
    return _cache_base() / f"numba-{cache_key()}"


_OWN_CACHE = not os.environ.get("NUMBA_CACHE_DIR")


class _KeyedLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba cache locator for heli3dof's own functions: ``cache_folder()/<package folder>``,
    the same wherever the package is installed or checked out."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        folder = Path(py_file).resolve().parent.relative_to(_ROOT)
        self._cache_path = str(cache_folder() / folder)

    def get_cache_path(self):
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _OWN_CACHE or not Path(py_file).resolve().is_relative_to(_ROOT):
            return None
        return super().from_function(py_func, py_file)


if _OWN_CACHE:
    caching.CacheImpl._locator_classes.insert(0, _KeyedLocator)


def prune_stale_caches(keep: int = KEEP) -> None:
    """Mark this version's cache folder as used and remove all but the ``keep`` most recently
    used ones (once per process)."""
    global _PRUNED
    if _PRUNED or not _OWN_CACHE:
        return
    _PRUNED = True
    prune(cache_folder(), keep)


def prune(current: Path, keep: int, recent: float = RECENT) -> list[Path]:
    """Touch ``current`` and remove the ``numba-*`` folders beside it but the ``keep`` most
    recently used and those used in the last ``recent`` seconds (``current`` always stays);
    returns the removed ones."""
    with contextlib.suppress(OSError):
        current.mkdir(parents=True, exist_ok=True)
        os.utime(current)
    others = sorted((f for f in current.parent.glob("numba-*") if f != current), key=_used,
                    reverse=True)  # fmt: skip
    now = time.time()
    removed = [f for f in others[max(keep - 1, 0) :] if now - _used(f) > recent]
    for stale in removed:
        shutil.rmtree(stale, ignore_errors=True)
    return removed


def _used(folder: Path) -> float:
    try:
        return folder.stat().st_mtime
    except OSError:
        return 0.0


class _Piece(CPUDispatcher):
    """A compiled piece without a Python entry point (numba builds and compiles no wrapper
    for it): a call from Python runs the Python function itself, on the same operations."""

    def __call__(self, *args, **kwargs):
        return self.py_func(*args, **kwargs)


def inline_njit(func=None, *, cache: bool = True):
    """``njit`` for a piece of physics or control on scalars and tuples that its callers
    inline: LLVM inlines it (``forceinline``), so a loop over lanes that calls it still
    vectorises, while numba compiles it once instead of copying its IR into every call site
    (numba's ``inline="always"``, which made the single-run and batch compiles about twice as
    long), and without the Python wrapper numba would compile for every function.
    ``error_model="numpy"``: a float division by zero gives inf or NaN (caught by the loops'
    finiteness rules) rather than a zero check that would keep LLVM from vectorising."""

    def decorate(f):
        if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]  # numba sets it at import
            return f
        options = dict(nopython=True, forceinline=True, error_model="numpy",
                       no_cpython_wrapper=True)  # fmt: skip
        piece = _Piece(py_func=f, locals={}, targetoptions=options)
        if cache:
            piece.enable_caching()
        return piece

    return decorate if func is None else decorate(func)


def specialised(*constants):
    """Decorator (under ``njit``) for a closure made once per value of ``constants``: renames
    it after them. numba names compiled symbols by qualified name, argument types and a
    per-process counter, so two closures of one name and signature compiled in different
    processes can get the same symbol; a process that loads both from the disk cache then
    links one to the other's code or environment (a crash, ``'descr' is NULL``, or silently
    the wrong kernel). A name per specialisation keeps them apart."""
    tag = "_".join(str(int(c)) for c in constants)

    def rename(func):
        func.__name__ = f"{func.__name__}_{tag}"
        func.__qualname__ = f"{func.__qualname__}_{tag}"
        return func

    return rename


# The compile notice and the Ctrl-C guard of compiled calls (``heli3dof.compiling``) listen to
# every numba compile from here on. A plain ``import``: the kernel cache is keyed by the
# ``from`` imports of compiled modules, and that module holds no kernel constant.
import heli3dof.compiling  # noqa: E402, F401

__all__ = [
    "cache_folder",
    "cache_key",
    "compiled_modules",
    "inline_njit",
    "njit",
    "prange",
    "prune_stale_caches",
    "specialised",
]

"""Keep numba's on-disk cache of the package's kernels in folders keyed per module.

numba's ``cache=True`` re-validates a cached function only against its own source file, so
an edit to a function it calls in another module (the aerodynamics called by the plant,
say) would leave stale machine code in use. A cache locator of ours, first in numba's
list, places the cache of each function defined in a module of ``uasfault_env``,
``detectors`` or ``agents`` in the folder ``<base>/<module>-<key>``, the key a hash of the
numba version and of the sources of that module and of every package module it imports,
directly or not. An edit recompiles the kernels of the edited module and of the modules
that import it; the others load from the cache. ``<base>`` is ``NUMBA_CACHE_DIR`` when set,
else ``~/.cache/uasfault/numba`` (``$XDG_CACHE_HOME/uasfault/numba``). Functions of other
modules (a test's own ``@njit``) keep numba's own locators. Imported first by each package,
before any compiled function is defined.

Which imports count: imports are read with :mod:`ast` wherever they are written (function
bodies and ``TYPE_CHECKING`` blocks included). ``import a.b`` depends on ``a.b``; ``from a
import b`` on the module ``a.b`` if there is one, else on ``a``; relative imports are
resolved. A package's ``__init__`` counts only where it is imported by name: Python runs it
on the way to a submodule, but the submodule's names do not come from it. Imports through
:mod:`importlib` are not seen (the packages have none).

Parsing every module is the costly part, so the keys of one version of the sources are
worked out once and kept in ``<base>/sources-<hash of all sources>/keys.json``; an import
then only reads and hashes the sources.

Each edit leaves the folders of the previous versions behind, so on import the folders of
versions other than the current one are pruned, module by module (and likewise the keys
files): those unused for :data:`MAX_AGE_S` and all but the :data:`KEEP_OTHERS` most
recently used. A folder is marked used (its modification time refreshed) when a process
defines a kernel cached in it. Folders of the earlier layout (``<base>/<16 hex digits>``,
one for every module) age out by the same rule.

The first time a process compiles one of the packages' kernels, rather than loading it, it
prints :data:`COMPILE_NOTICE` to stderr, once. The packages' kernels compile without
numba's C-callable wrapper (``no_cfunc_wrapper``: only a kernel passed as a first-class
function needs it, and none is).

**Compiling in a child.** :func:`compile_in_child` starts a child process that compiles
kernels for given arguments into this same cache while the caller goes on (its other
kernels compile meanwhile, on another core); :meth:`ChildCompile.wait` then waits for it
before the first call, which loads the kernel from the cache. The child starts only when
a kernel is neither in memory nor in the cache for those argument types, another core
stands idle and ``UASFAULT_COMPILE_CHILD`` is not ``0`` (``1``: whatever the load). A
child that fails, is killed or outlives :data:`CHILD_TIMEOUT_S` changes nothing but the
time: the call then compiles in the caller. The child exits when its parent does (it
watches its parent's pid) and is killed at the parent's exit; it compiles the same code
as the parent would, so results do not depend on which process compiled.
"""

from __future__ import annotations

import ast
import atexit
import hashlib
import importlib
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numba
from numba.core import caching, event

#: The packages whose kernels this module caches.
PACKAGES = ("uasfault_env", "detectors", "agents")
#: Cache folders of other versions kept per module, most recently used first.
KEEP_OTHERS = 8
#: Folders of other versions unused for longer than this are removed (s).
MAX_AGE_S = 14 * 24 * 3600.0
#: Printed to stderr when a process first compiles one of the packages' kernels.
COMPILE_NOTICE = "uasfault: compiling numba kernels, first run only (up to a few minutes)..."
#: Group of the folders that hold the keys of one version of the sources.
KEYS_GROUP = "sources"
_KEYS_FILE = "keys.json"
#: A child compile that takes longer than this is killed, and the caller compiles (s).
CHILD_TIMEOUT_S = 900.0
#: Environment variable: ``0`` keeps every compilation in the calling process.
CHILD_VARIABLE = "UASFAULT_COMPILE_CHILD"
_ENTRY = re.compile(r"(?:(?P<group>[A-Za-z_][\w.]*)-)?(?P<key>[0-9a-f]{16})")


def _digest(parts: Iterable[bytes]) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(hashlib.sha256(part).digest())
    return digest.hexdigest()[:16]


class SourceTree:
    """The modules of some packages under a root folder, their imports and cache keys.

    Args:
        root: The folder that holds the packages (the repository, or ``site-packages``).
        packages: Names of the packages (folders under ``root``), searched recursively.
    """

    def __init__(self, root: Path, packages: Sequence[str]) -> None:
        self.root = root.resolve()
        self.packages = tuple(packages)
        self.files: dict[str, Path] = {}
        for package in self.packages:
            for path in sorted((self.root / package).rglob("*.py")):
                parts = path.relative_to(self.root).with_suffix("").parts
                self.files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
        self.sources = {module: path.read_bytes() for module, path in self.files.items()}
        self.version = _digest([numba.__version__.encode(), *(
            name.encode() + b"\0" + source for name, source in sorted(self.sources.items()))])
        """Hash of the numba version and of every module's name and source."""
        self._by_path = {str(path): module for module, path in self.files.items()}

    def module_at(self, py_file: str) -> str | None:
        """The module whose source is ``py_file``, or None if it is not in the tree."""
        return self._by_path.get(os.path.realpath(py_file))

    def imports(self, module: str) -> set[str]:
        """The tree's modules that ``module`` imports (directly), by the rules above."""
        path = self.files[module]
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        found: set[str] = set()
        for node in ast.walk(ast.parse(self.sources[module], filename=str(path))):
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # from . import x, from ..a import x
                    parts = package.split(".")
                    parent = parts[:len(parts) - node.level + 1]
                    base = ".".join([*parent, base] if base else parent)
                for alias in node.names:
                    name = f"{base}.{alias.name}"
                    found.add(name if name in self.files else base)
        return (found & self.files.keys()) - {module}

    def keys(self) -> dict[str, str]:
        """Each module's cache key: a hash of the numba version and of the names and
        sources of the module and of every module it imports, transitively."""
        graph = {module: self.imports(module) for module in self.files}
        keys = {}
        for module in self.files:
            closure, todo = {module}, [module]
            while todo:
                for dep in graph[todo.pop()] - closure:
                    closure.add(dep)
                    todo.append(dep)
            keys[module] = _digest([numba.__version__.encode(), *(
                name.encode() + b"\0" + self.sources[name] for name in sorted(closure))])
        return keys


def load_keys(tree: SourceTree, base: Path) -> dict[str, str]:
    """``tree.keys()``, read from ``base`` if this version of the sources was seen before,
    else worked out and stored there. Marks the keys' folder used."""
    folder = base / f"{KEYS_GROUP}-{tree.version}"
    path = folder / _KEYS_FILE
    try:
        keys = json.loads(path.read_text())
        if isinstance(keys, dict) and keys.keys() == tree.files.keys():
            os.utime(folder)
            return keys
    except (OSError, ValueError):
        pass  # not seen before (or a damaged file): work the keys out again
    keys = tree.keys()
    folder.mkdir(parents=True, exist_ok=True)
    partial = folder / f"{_KEYS_FILE}.{os.getpid()}.tmp"
    partial.write_text(json.dumps(keys, indent=0, sort_keys=True))
    partial.replace(path)  # atomic: a concurrent reader sees the whole file or none
    return keys


def prune(base: Path, current: Mapping[str, str], now: float | None = None) -> list[Path]:
    """Remove stale cache folders of other versions under ``base``.

    Only folders named like ours are touched: ``<group>-<key>`` (``group`` a module, or
    :data:`KEYS_GROUP`) and ``<key>`` (the earlier layout, group ``""``), ``key`` 16 hex
    digits. In each group, the folder of the ``current`` key (``current``: group -> key) is
    kept; of the others, those last used more than :data:`MAX_AGE_S` ago (``now``: a time
    stamp, default the clock) and all but the :data:`KEEP_OTHERS` most recent are removed.
    Returns the removed folders; errors (a folder another process removes first,
    permissions) are ignored.
    """
    now = time.time() if now is None else now
    groups: dict[str, list[tuple[float, Path]]] = {}
    try:
        for entry in base.iterdir():
            match = _ENTRY.fullmatch(entry.name)
            if match is None or not entry.is_dir():
                continue
            group = match["group"] or ""
            if current.get(group) != match["key"]:
                groups.setdefault(group, []).append((entry.stat().st_mtime, entry))
    except OSError:
        return []
    stale = []
    for others in groups.values():
        others.sort(reverse=True)
        stale += [path for rank, (mtime, path) in enumerate(others)
                  if rank >= KEEP_OTHERS or now - mtime > MAX_AGE_S]
    for path in stale:
        shutil.rmtree(path, ignore_errors=True)
    return stale


class PackageLocator(caching._CacheLocator):
    """numba cache locator for the functions of one source tree: ``<base>/<module>-<key>``.

    :func:`install` makes a subclass bound to a tree, its keys and a base folder.
    """

    tree: ClassVar[SourceTree]
    base: ClassVar[Path]
    keys: ClassVar[dict[str, str]]
    _used: ClassVar[set[Path]]

    def __init__(self, folder: Path, key: str, lineno: int) -> None:
        self._folder = folder
        self._key = key
        self._lineno = lineno

    def get_cache_path(self) -> str:
        return str(self._folder)

    def get_source_stamp(self) -> str:
        return self._key

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def folder(cls, module: str) -> Path:
        """The cache folder of ``module``'s kernels."""
        return cls.base / f"{module}-{cls.keys[module]}"

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> PackageLocator | None:
        module = cls.tree.module_at(py_file)
        if module is None:
            return None
        folder = cls.folder(module)
        if folder not in cls._used:
            folder.mkdir(exist_ok=True)
            os.utime(folder)  # marks this version used
            cls._used.add(folder)
        return cls(folder, cls.keys[module], py_func.__code__.co_firstlineno)


class _CompileNotice(event.Listener):
    """Prints :data:`COMPILE_NOTICE` when a process first compiles a kernel of
    ``packages`` (numba sends ``numba:compile`` only when it compiles, not when it loads),
    and has the packages' kernels compile without a C-callable wrapper (numba builds one
    for every kernel by default)."""

    shown: ClassVar[bool] = False

    def __init__(self, packages: tuple[str, ...]) -> None:
        self._packages = packages

    def on_start(self, ev: event.Event) -> None:
        dispatcher = ev.data["dispatcher"]
        if dispatcher.py_func.__module__.partition(".")[0] not in self._packages:
            return
        dispatcher.targetoptions["no_cfunc_wrapper"] = True  # read as this compile begins
        _CompileNotice.show()

    @staticmethod
    def show() -> None:
        """Print the notice, unless this process did already."""
        if not _CompileNotice.shown:
            _CompileNotice.shown = True
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


class ChildCompile:
    """A child process compiling kernels into the cache (see :func:`compile_in_child`).

    Copies of it (pickle, deepcopy) and its state in a forked process are inert: only the
    process that started the child waits for it.
    """

    def __init__(self, process: subprocess.Popen[bytes]) -> None:
        self._process: subprocess.Popen[bytes] | None = process
        self._owner = os.getpid()

    def wait(self) -> bool:
        """Wait for the child (killed after :data:`CHILD_TIMEOUT_S`); returns whether it
        compiled everything (else the kernels compile in the caller as they are called)."""
        process = self._process
        if process is None or os.getpid() != self._owner:
            return False
        try:
            return process.wait(CHILD_TIMEOUT_S) == 0
        except subprocess.TimeoutExpired:
            _stop(process)
            return False

    def __getstate__(self) -> dict[str, Any]:
        return {"_process": None, "_owner": -1}


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.kill()
    process.wait()


_CHILDREN: list[subprocess.Popen[bytes]] = []
#: The children started, by their requests: a request already under way is not repeated.
_STARTED: dict[bytes, ChildCompile] = {}


def _stop_children() -> None:
    for process in _CHILDREN:
        _stop(process)


atexit.register(_stop_children)


def _cached(kernel: Any, signature: tuple[Any, ...]) -> bool:
    """Whether ``kernel`` has compiled code for ``signature`` in memory or in the cache."""
    if signature in kernel.overloads:
        return True
    cache = kernel._cache
    try:
        key = cache._index_key(signature, kernel.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # no usable cache: numba compiles as it would
        return True


def _cpu_times() -> tuple[int, int]:
    """Idle and total jiffies of all cores since boot (``/proc/stat``)."""
    with open("/proc/stat") as stat:
        fields = [int(v) for v in stat.readline().split()[1:]]
    return fields[3] + fields[4], sum(fields)


def _idle_cores(window: float = 0.1) -> float:
    """About how many cores of this process's stand idle: the machine's idle share over
    ``window`` seconds (``/proc/stat``; elsewhere the load average of the last minute)
    times its cores, at most the cores this process may use."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count() or 1
    try:
        idle0, total0 = _cpu_times()
        time.sleep(window)
        idle1, total1 = _cpu_times()
        idle = (idle1 - idle0) / max(total1 - total0, 1) * (os.cpu_count() or 1)
    except (OSError, ValueError, IndexError):
        idle = (os.cpu_count() or 1) - os.getloadavg()[0]
    return min(idle, usable - 1.0)


def compile_in_child(calls: Sequence[tuple[Any, Sequence[Any]]]) -> ChildCompile | None:
    """Start compiling numba kernels, each for the types of its arguments (``calls``:
    ``(kernel, args)``, a kernel a ``cache=True`` dispatcher of the packages defined at a
    module's top level), in a child process, into the cache, in order. None, and nothing
    started, when they are all in memory or in the cache already, when
    ``UASFAULT_COMPILE_CHILD`` is ``0``, or, unless it is ``1``, when no other core stands
    idle (:func:`_idle_cores` below 0.8: on one core, or on a busy machine, the child would
    only take turns with this process and compile some callees a second time)."""
    setting = os.environ.get(CHILD_VARIABLE)
    if setting == "0":
        return None
    requests = [((kernel.py_func.__module__, kernel.py_func.__qualname__), signature)
                for kernel, args in calls
                for signature in [tuple(map(numba.typeof, args))]
                if not _cached(kernel, signature)]
    if not requests or (setting != "1" and _idle_cores() < 0.8):
        return None
    under_way = _STARTED.get(pickle.dumps(requests))
    if under_way is not None and under_way._owner == os.getpid():
        return under_way
    payload = pickle.dumps({"path": sys.path, "parent": os.getpid(), "kernels": requests})
    process = subprocess.Popen([sys.executable, "-c", _CHILD_MAIN], stdin=subprocess.PIPE,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    assert process.stdin is not None
    process.stdin.write(payload)
    process.stdin.close()
    _CHILDREN.append(process)
    _CompileNotice.show()  # this process will not see the child's compile events
    child = _STARTED[pickle.dumps(requests)] = ChildCompile(process)
    return child


#: The child's program: the parent's module path first (the packages the parent runs, not
#: those of the child's working folder), then :func:`_child`.
_CHILD_MAIN = ("import pickle, sys; request = pickle.loads(sys.stdin.buffer.read()); "
               "sys.path[:] = request['path']; "
               "from uasfault_env._numba_cache import _child; _child(request)")


def _child(request: dict[str, Any]) -> None:
    """The child of :func:`compile_in_child`: compiles the kernels of ``request``."""
    parent = request["parent"]

    def watch() -> None:  # exit with the parent
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    for (module, name), signature in request["kernels"]:
        getattr(importlib.import_module(module), name).compile(signature)


def _writable(base: Path) -> Path:
    """``base``, created if missing; or, if it cannot be written, a private temporary
    folder removed at exit (with a warning: every run then compiles)."""
    try:
        base.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=base).close()
        return base
    except OSError as error:
        fallback = Path(tempfile.mkdtemp(prefix="uasfault-numba-"))
        atexit.register(shutil.rmtree, fallback, ignore_errors=True)
        warnings.warn(f"uasfault: the numba cache folder {base} is not writable ({error}); "
                      f"kernels compile into {fallback} for this process only (set "
                      "NUMBA_CACHE_DIR to a writable folder)", stacklevel=2)
        return fallback


def install(tree: SourceTree, base: Path) -> type[PackageLocator]:
    """Cache the kernels of ``tree`` under ``base``: a locator first in numba's list, the
    compile notice for its packages, and the stale folders under ``base`` pruned.

    Returns the locator (its ``base`` is a temporary folder if ``base`` is not writable).
    """
    base = _writable(base)
    keys = load_keys(tree, base)

    class Locator(PackageLocator):
        pass

    Locator.tree, Locator.base, Locator.keys, Locator._used = tree, base, keys, set()
    # mypy reads numba's list as one of constructors (py_func, py_file); numba only calls
    # their from_function.
    caching.CacheImpl._locator_classes.insert(0, Locator)  # type: ignore[arg-type]
    event.register("numba:compile", _CompileNotice(tree.packages))
    prune(base, {**keys, KEYS_GROUP: tree.version})
    return Locator


def configure() -> type[PackageLocator]:
    """Install the locator for this distribution's packages under ``NUMBA_CACHE_DIR`` or
    the user's cache folder."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    base = Path(user) if user else Path(os.environ.get(
        "XDG_CACHE_HOME", Path.home() / ".cache")) / "uasfault" / "numba"
    return install(SourceTree(Path(__file__).resolve().parent.parent, PACKAGES), base)


LOCATOR = configure()
"""The locator of the packages' kernels (``LOCATOR.folder(module)``: a module's folder)."""

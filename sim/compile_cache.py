"""Where numba caches the compiled code: a folder named by a content hash of every source file of it.

Numba's own cache (``cache=True``) checks only the defining file of a compiled function; a caller
compiled in one file keeps the machine code of the kernels it called from other files, however they
changed since. So the whole cache lives in ``<base>/gustguard-<hash>``: ``<hash>`` covers every
file under the package roots (``sim/``, ``app/``, found by path, never imported) that compiles code
(imports numba, llvmlite or ``sim.kernel``) and every file of those roots that such a file imports,
transitively (the constants numba folds in come from there). Any edit of one of them names a new
folder, so everything recompiles once; unchanged sources load the cache.

``<base>`` is ``$NUMBA_CACHE_DIR`` when the user set it, else ``$XDG_CACHE_HOME/gustguard/numba``
(``~/.cache/gustguard/numba``), else a folder under the system's temporary one when neither is
writable. Only the ``KEEP_FOLDERS`` most recently used hash folders are kept, and any used in the
last hour.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterable, MutableMapping
from pathlib import Path

KEEP_FOLDERS = 3
IDLE_S = 3600.0  # a hash folder used this recently is never pruned
FOLDER_PREFIX = "gustguard-"
# set next to NUMBA_CACHE_DIR, so that a child process recognises the hash folder it inherits
BASE_ENV = "GUSTGUARD_NUMBA_CACHE_BASE"

_FOLDER_RE = re.compile(re.escape(FOLDER_PREFIX) + r"[0-9a-f]{16}")
# an import of one of these marks a file that compiles code (or defines how numba compiles it)
_COMPILES_MARKS = (b"from numba", b"import numba", b"from llvmlite", b"import llvmlite", b"from sim.kernel import",
                   b"import sim.kernel")
_IMPORT_RE = re.compile(rb"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)"
                        rb"|import[ \t]+([^\n]*))", re.M)

_configured: Path | None = None
_done = False


def package_roots() -> tuple[Path, ...]:
    """The folders of the packages whose compiled code is cached: ``sim/`` and, beside it, ``app/``."""
    top = Path(__file__).resolve().parents[1]
    return tuple(p for p in (top / "sim", top / "app") if p.is_dir())


def _imported_files(module_of: str, text: bytes, files: dict[str, str]) -> set[str]:
    """The modules among ``files`` (dotted module name -> path) that module ``module_of`` imports, at any
    indentation."""
    package = module_of.split(".")[:-1] if not files[module_of].endswith("__init__.py") else module_of.split(".")
    found: set[str] = set()
    for m in _IMPORT_RE.finditer(text):
        if m.group(3) is not None:  # import a.b as c, d
            modules = [part.split()[0] for part in m.group(3).decode().split(",") if part.split()]
            names: list[str] = []
        else:
            module = m.group(1).decode()
            dots = len(module) - len(module.lstrip("."))
            if dots:
                module = ".".join(package[: len(package) - dots + 1] + ([module[dots:]] if module[dots:] else []))
            modules = [module]
            listed = re.sub(r"#[^\n]*", "", m.group(2).decode()).strip().strip("()")
            names = [n.split()[0] for n in listed.split(",") if n.split()]
        for module in modules:
            for dotted in [module] + [f"{module}.{n}" for n in names]:
                if dotted in files:
                    found.add(dotted)
    return found


def _python_files(roots: list[Path]) -> dict[str, str]:
    """Dotted module name -> path of every ``.py`` file under ``roots`` (``a/b/__init__.py`` is ``a.b``)."""
    files: dict[str, str] = {}
    for root in roots:
        top = len(str(root.parent)) + 1
        for folder, subfolders, names in os.walk(root):
            subfolders[:] = [d for d in subfolders if d != "__pycache__" and not d.startswith(".")]
            for name in names:
                if name.endswith(".py"):
                    path = os.path.join(folder, name)
                    dotted = path[top:-3].replace(os.sep, ".")
                    files[dotted[: -len(".__init__")] if name == "__init__.py" else dotted] = path
    return files


def _compiled_texts(roots: list[Path]) -> dict[str, bytes]:
    files = _python_files(roots)
    texts = {}
    for module, path in files.items():
        with open(path, "rb") as f:
            texts[module] = f.read()
    todo = [m for m, text in texts.items() if any(mark in text for mark in _COMPILES_MARKS)]
    seen = set(todo)
    while todo:
        module = todo.pop()
        for dep in _imported_files(module, texts[module], files):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return {files[m]: texts[m] for m in seen}


def compiled_sources(roots: Iterable[Path] | None = None) -> list[Path]:
    """Every ``.py`` file under ``roots`` that compiles code, with the files of ``roots`` it imports
    (transitively), sorted."""
    roots = [Path(r).resolve() for r in (package_roots() if roots is None else roots)]
    return sorted(Path(p) for p in _compiled_texts(roots))


def sources_digest(roots: Iterable[Path] | None = None) -> str:
    """16 hex digits of SHA-256 over the relative paths and contents of ``compiled_sources(roots)``."""
    roots = [Path(r).resolve() for r in (package_roots() if roots is None else roots)]
    h = hashlib.sha256()
    texts = _compiled_texts(roots)
    for path in sorted(texts):
        h.update(os.path.relpath(path, roots[0].parent).encode() + b"\0" + texts[path] + b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


def _bases(environ: MutableMapping[str, str]) -> list[Path]:
    user, inherited = environ.get("NUMBA_CACHE_DIR", ""), environ.get(BASE_ENV, "")
    fallback = Path(tempfile.gettempdir()) / f"gustguard-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"
    if user:
        u = Path(user)
        if inherited and u.parent == Path(inherited) and _FOLDER_RE.fullmatch(u.name):
            return [Path(inherited), fallback]  # the hash folder a parent process chose: recomputed
        return [u, fallback]
    xdg = environ.get("XDG_CACHE_HOME", "")
    return [(Path(xdg) if xdg else Path.home() / ".cache") / "gustguard" / "numba", fallback]


def _last_used_s(folder: Path) -> float:
    """When ``folder`` was last chosen (``configure`` touches it) or written to (numba writes into its
    subfolders)."""
    times = [folder.stat().st_mtime]
    with os.scandir(folder) as entries:
        times += [e.stat().st_mtime for e in entries if e.is_dir()]
    return max(times)


def prune(base: Path, keep: Path, keep_n: int = KEEP_FOLDERS, idle_s: float = IDLE_S) -> list[Path]:
    """Remove the hash folders under ``base`` but ``keep``, the ``keep_n - 1`` most recently used others
    and any used in the last ``idle_s`` seconds (a process still running may write there); return the
    removed ones. Folders of other names are left alone."""
    used: list[tuple[float, Path]] = []
    try:
        for p in base.iterdir():
            if p != keep and _FOLDER_RE.fullmatch(p.name) and p.is_dir():
                used.append((_last_used_s(p), p))
    except OSError:
        return []
    used.sort(reverse=True)
    now = time.time()
    removed = [p for t, p in used[max(keep_n - 1, 0):] if now - t > idle_s]
    for p in removed:
        shutil.rmtree(p, ignore_errors=True)
    return removed


def configure(roots: Iterable[Path] | None = None, environ: MutableMapping[str, str] | None = None) -> Path | None:
    """Point numba's cache (``numba.config.CACHE_DIR`` and ``$NUMBA_CACHE_DIR``) at the hash folder of
    ``roots``' compiled sources and prune old folders; return it, or None when no folder is writable
    (then nothing should be cached). Must run before any cached function is decorated."""
    from numba.core import config

    environ = os.environ if environ is None else environ
    digest = sources_digest(roots)
    for base in _bases(environ):
        folder = base / f"{FOLDER_PREFIX}{digest}"
        if _writable(folder):
            break
    else:
        return None
    os.utime(folder)  # most recently used, for prune
    prune(base, folder)
    environ["NUMBA_CACHE_DIR"] = str(folder)
    environ[BASE_ENV] = str(base)
    config.CACHE_DIR = str(folder)
    return folder


def ensure() -> Path | None:
    """``configure()`` once per process; the folder it chose (None: caching off)."""
    global _configured, _done
    if not _done:
        _configured, _done = configure(), True
    return _configured

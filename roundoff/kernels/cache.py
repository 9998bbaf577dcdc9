"""The kernels' on-disk cache: every file verified before it is used, or not used.

numba's own cache trusts its files: a truncated, emptied or swapped file makes every
later call raise until someone deletes the folder, and a flipped bit in the machine
code is loaded and run (wrong answers or a crash). Here each file numba writes carries
the SHA-256 of its bytes bound to its own name and folder, and the index records the
digest of every data file it points to; a file whose digest does not match, or that
fails to load, is one warning (:class:`KernelCacheWarning`) and the kernel is compiled
again and the entry rewritten. Only the one folder :func:`cache_dir` is ever used
(never ``__pycache__`` beside the sources); where it cannot be written the kernels are
compiled in each process without a cache, and that is said once.

Each compiled kernel's LLVM IR is kept beside its machine code (compressed, verified
the same way): numba cannot show the code of a kernel loaded from its cache, and the
tests that read the generated code (float32 arithmetic only, vectorised loops) read it
from there instead of compiling every kernel a second time.
"""

# numba's caching classes have no type hints.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import contextlib
import hashlib
import itertools
import os
import pickle
import tempfile
import threading
import warnings
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    IndexDataCacheFile,
    _CacheLocator,
)

#: The first bytes of every file this cache writes (a format of ours, not numba's).
MAGIC = b"roundoff-kernel-cache-1\n"
_DIGEST = 32


class KernelCacheWarning(UserWarning):
    """A cache file failed its check or could not be loaded, or the cache folder cannot be
    written; the kernel is compiled afresh (the answer is never affected)."""


class CacheDamaged(Exception):
    """A cache file whose bytes are not the ones written for it."""


_warned: set[str] = set()
_warn_lock = threading.Lock()


def _warn_once(key: str, message: str) -> None:
    with _warn_lock:
        if key in _warned:
            return
        _warned.add(key)
    warnings.warn(message, KernelCacheWarning, stacklevel=3)


def _seal(folder: str, name: str, payload: bytes) -> bytes:
    """``payload`` as stored in the file ``name`` of ``folder``: magic, digest, payload."""
    return MAGIC + _digest(folder, name, payload) + payload


def _digest(folder: str, name: str, payload: bytes) -> bytes:
    h = hashlib.sha256()
    h.update(os.path.basename(folder).encode() + b"\0" + name.encode() + b"\0")
    h.update(payload)
    return h.digest()


def _unseal(folder: str, name: str, blob: bytes) -> bytes:
    """The payload of a stored file, or :class:`CacheDamaged`."""
    head = len(MAGIC) + _DIGEST
    if len(blob) < head or not blob.startswith(MAGIC):
        raise CacheDamaged(f"{name}: not a roundoff cache file ({len(blob)} bytes)")
    payload = blob[head:]
    if blob[len(MAGIC) : head] != _digest(folder, name, payload):
        raise CacheDamaged(f"{name}: its SHA-256 does not match its bytes")
    return payload


def writable(folder: str) -> str | None:
    """None when files can be created in ``folder`` (made if missing), else the reason.

    Parameters
    ----------
    folder : str

    Returns
    -------
    str or None
    """
    try:
        os.makedirs(folder, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as e:
        return f"{type(e).__name__}: {e.strerror or e}"
    return None


class _Locator(_CacheLocator):
    """The versioned cache folder, and nowhere else."""

    folder = ""
    stamp = ""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._lineno = py_func.__code__.co_firstlineno

    def ensure_cache_path(self) -> None:
        os.makedirs(self.folder, exist_ok=True)

    def get_cache_path(self) -> str:
        return self.folder

    def get_source_stamp(self) -> str:
        # The folder is named by a digest of every kernel source: within it, the stamp
        # is that digest (not a file's mtime, which a fresh checkout changes).
        return self.stamp

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> _Locator:
        return cls(py_func, py_file)


class _Impl(CompileResultCacheImpl):
    _locator_classes = [_Locator]  # noqa: RUF012 (numba reads it from the class)


class _VerifiedFile(IndexDataCacheFile):
    """numba's index + data files, each sealed; the index holds each data file's digest."""

    def _read(self, name: str) -> bytes:
        with open(os.path.join(self._cache_path, name), "rb") as f:
            return _unseal(self._cache_path, name, f.read())

    def _write(self, name: str, payload: bytes) -> None:
        with self._open_for_write(os.path.join(self._cache_path, name)) as f:
            f.write(_seal(self._cache_path, name, payload))

    def _load_index(self) -> dict[Any, Any]:
        """The index ({} when missing or of another version); CacheDamaged when damaged."""
        try:
            payload = self._read(self._index_name)
        except FileNotFoundError:
            return {}
        version, stamp, overloads = pickle.loads(payload)
        if version != self._version or stamp != self._source_stamp:
            return {}
        return dict(overloads)

    def _save_index(self, overloads: dict[Any, Any]) -> None:
        self._write(self._index_name, self._dump((self._version, self._source_stamp, overloads)))

    @contextlib.contextmanager
    def _locked(self, exclusive: bool) -> Iterator[None]:
        """The index and its data files held still: exclusive to rewrite them (one writer
        at a time: two processes compiling one kernel into one folder would otherwise
        interleave their data and index files), shared to read them. A reader takes the
        lock only if a writer made its file (a folder no one writes is never written)."""
        try:
            import fcntl
        except ImportError:  # no flock (Windows): each file is still replaced atomically
            yield
            return
        path = self._index_path + ".lock"
        try:
            f = open(path, "ab" if exclusive else "rb")
        except OSError:
            yield
            return
        with f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)

    def save(self, key: Any, data: Any, ir: str | None = None) -> None:
        """The data file first, then the index entry that names it with its digest."""
        payload = self._dump(data)
        with self._locked(exclusive=True):
            self._save_locked(key, payload, ir)

    def _save_locked(self, key: Any, payload: bytes, ir: str | None) -> None:
        try:
            overloads = self._load_index()
        except Exception:  # a damaged index is rewritten
            overloads = {}
        entry = overloads.get(key)
        if entry is None:
            used = {e[0] for e in overloads.values()}
            name = next(n for n in map(self._data_name, itertools.count(1)) if n not in used)
        else:
            name = entry[0]
        self._write(name, payload)
        if ir is not None:
            self._write(name + ".ll.z", zlib.compress(ir.encode()))
        overloads[key] = (name, hashlib.sha256(payload).hexdigest())
        self._save_index(overloads)

    def load(self, key: Any) -> Any:
        """The entry's data, None when there is none; CacheDamaged when it is damaged."""
        with self._locked(exclusive=False):
            entry = self._load_index().get(key)
            if entry is None:
                return None
            name, digest = entry
            try:
                payload = self._read(name)
            except FileNotFoundError:
                return None
        if hashlib.sha256(payload).hexdigest() != digest:
            raise CacheDamaged(f"{name}: not the file its index entry was written for")
        return pickle.loads(payload)

    def flush(self) -> None:
        with self._locked(exclusive=True):
            self._save_index({})


class VerifiedCache(FunctionCache):
    """numba's per-function cache over :class:`_VerifiedFile`, in :func:`cache_dir` only.

    Loading never raises: a damaged or unloadable entry is a warning and a cache miss
    (numba then compiles and saves a fresh entry). Saving into a folder that cannot be
    written is skipped (said once).
    """

    _impl_class = _Impl

    def __init__(self, py_func: Any, can_write: bool = True) -> None:
        super().__init__(py_func)
        self._verified = _VerifiedFile(
            cache_path=self._cache_path,
            filename_base=self._impl.filename_base,
            source_stamp=self._impl.locator.get_source_stamp(),
        )
        self._cache_file = self._verified
        self._can_write = can_write

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        """The cached compile result of ``sig``, or None (missing, damaged, unloadable).

        Parameters
        ----------
        sig : numba signature
        target_context : numba target context

        Returns
        -------
        CompileResult or None
        """
        try:
            return super().load_overload(sig, target_context)
        except Exception as e:  # damage, or numba failing to rebuild a cached result
            _warn_once(
                f"{self._verified._index_path}:{e}",
                f"roundoff: the cached kernel {self._impl.filename_base} in "
                f"{self._cache_path} failed its check ({type(e).__name__}: {e}); "
                "compiling it again",
            )
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        """Store a compile result with its LLVM IR (skipped where the folder is read-only).

        Parameters
        ----------
        sig : numba signature
        data : CompileResult
        """
        if not self._can_write or not self._enabled or not self._impl.check_cachable(data):
            return
        key = self._index_key(sig, data.codegen)
        try:
            ir = data.library.get_llvm_str()
        except Exception:  # IR is for inspection only
            ir = None
        try:
            self._verified.save(key, self._impl.reduce(data), ir)
        except OSError as e:
            _warn_once(
                f"save:{self._cache_path}",
                f"roundoff: cannot write the kernel cache {self._cache_path} ({e}); "
                "kernels are compiled without caching",
            )


def configure(folder: str, stamp: str) -> str | None:
    """Point every kernel's cache at ``folder``; the reason it cannot be written, if any.

    Parameters
    ----------
    folder : str
        The versioned cache folder.
    stamp : str
        The digest of the kernel sources (every entry is valid for it only).

    Returns
    -------
    str or None
        None when the folder can be written.
    """
    _Locator.folder = folder
    _Locator.stamp = stamp
    return writable(folder)


def attach(dispatcher: Any, can_write: bool, readable: bool) -> Any:
    """Give a numba dispatcher the verified cache (or none when the folder is unusable).

    Parameters
    ----------
    dispatcher : numba dispatcher
        Made without numba's cache.
    can_write : bool
        New entries may be written.
    readable : bool
        The folder exists and can be read (a read-only cache is still used).

    Returns
    -------
    numba dispatcher
    """
    if can_write or readable:
        dispatcher._cache = VerifiedCache(dispatcher.py_func, can_write=can_write)
    return dispatcher


def recorded_ir(folder: str | Path) -> dict[str, str]:
    """The LLVM IR kept beside each cached kernel, by data file name (verified).

    Parameters
    ----------
    folder : str or Path
        A cache folder.

    Returns
    -------
    dict of str to str
        Entries that fail their check are left out.
    """
    out = {}
    for path in sorted(Path(folder).glob("*.ll.z")):
        try:
            out[path.name[: -len(".ll.z")]] = zlib.decompress(
                _unseal(str(folder), path.name, path.read_bytes())
            ).decode()
        except (CacheDamaged, OSError, zlib.error):
            continue
    return out


def entries(folder: str | Path) -> list[tuple[str, str, str]]:
    """Every verified index entry of a cache folder: (file base, signature, data file).

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    list of (str, str, str)
        The file base names the kernel (module.qualname-line.pyXY), the signature is
        numba's text of the argument types; damaged indexes are left out.
    """
    out = []
    for path in sorted(Path(folder).glob("*.nbi")):
        try:
            _, _, overloads = pickle.loads(_unseal(str(folder), path.name, path.read_bytes()))
        except Exception:
            continue
        for key, (name, _digest_hex) in overloads.items():
            out.append((path.name[: -len(".nbi")], str(key[0]), name))
    return out


__all__ = [
    "MAGIC",
    "CacheDamaged",
    "KernelCacheWarning",
    "VerifiedCache",
    "attach",
    "configure",
    "entries",
    "recorded_ir",
    "writable",
]

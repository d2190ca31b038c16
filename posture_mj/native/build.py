"""Build the feedback plugin on first use and load it into this process.

The C source (``feedback.c``, shipped as package data) is compiled with the machine's C
compiler against the headers that the installed mujoco wheel ships (``mujoco/include``) and
linked to the wheel's own ``libmujoco.so.<version>`` (Python loads libmujoco ``RTLD_LOCAL``,
so the plugin must name it to resolve MuJoCo's symbols).  The in-step noise links numpy's
own ziggurat statically (``numpy/random/lib/libnpyrandom.a``, with ``numpy/random/bitgen.h``
from ``numpy.get_include()``), so its normal variates are numpy's bit for bit; a numpy without
them, or a link with it that fails, gives a plugin without noise (built with
``-DPOSTURE_MJ_NO_NOISE``, cached apart; :func:`noise_built`; the engine then draws the
noise).  ``-Wl,-z,defs`` makes a missing symbol a link error, not a load error.
The binary depends on the exact mujoco version (struct layouts) and on numpy's code, so it is
cached per version and source:

    ``$POSTURE_MJ_NATIVE_CACHE`` or ``${XDG_CACHE_HOME:-~/.cache}/posture_mj/native``
    ``/<mujoco version>-<sha256 of source, flags, compiler, numpy version>/posture_mj_feedback.so``

Builders take a lock (``fcntl.flock`` on ``build.lock`` in that folder), compile into a
temporary file and rename it into place, so concurrent processes never load a half-written
library.  ``mujoco.mj_version()`` must equal the headers' ``mjVERSION_HEADER``.  Registration
is once per process (a second ``mj_loadPluginLibrary`` of another copy of the same plugin is a
MuJoCo FatalError): the first successful load is remembered and reused.

Nothing here raises unless asked: :func:`ensure` returns ``(ok, reason)``; ``require=True``
turns a failure into a :class:`~posture_mj.errors.PostureError`.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import mujoco

from ..errors import PostureError

SOURCE = Path(__file__).with_name("feedback.c")
LIBRARY = "posture_mj_feedback.so"
#: Environment variables: the cache folder, the compiler, and "0" to disable the native path.
CACHE_ENV, CC_ENV, DISABLE_ENV = "POSTURE_MJ_NATIVE_CACHE", "POSTURE_MJ_CC", "POSTURE_MJ_NATIVE"
#: No fused multiply-add: the plugin must round like the Python controllers (numpy).
CFLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC")

_lock = threading.Lock()
_loaded: Path | None = None  # the library registered in this process
_loaded_noise = False  # whether it was built with the in-step noise
_failed: str | None = None  # why the first attempt failed (not retried in this process)


def mujoco_dir() -> Path:
    return Path(mujoco.__file__).parent


def include_dir() -> Path:
    return mujoco_dir() / "include"


def header_version() -> int | None:
    """``mjVERSION_HEADER`` of the wheel's headers (None when they are missing)."""
    header = include_dir() / "mujoco" / "mujoco.h"
    try:
        text = header.read_text()
    except OSError:
        return None
    found = re.search(r"#define\s+mjVERSION_HEADER\s+(\d+)", text)
    return int(found.group(1)) if found else None


def mujoco_library() -> Path | None:
    """The wheel's ``libmujoco.so.<version>``."""
    exact = mujoco_dir() / f"libmujoco.so.{mujoco.__version__}"
    if exact.exists():
        return exact
    found = sorted(mujoco_dir().glob("libmujoco.so.*"))
    return found[0] if found else None


def npyrandom() -> tuple[Path, Path] | None:
    """numpy's ``(include folder, libnpyrandom.a)`` for the in-step noise, None if absent."""
    import numpy

    include = Path(numpy.get_include())
    lib = Path(numpy.__file__).parent / "random" / "lib" / "libnpyrandom.a"
    if (include / "numpy" / "random" / "bitgen.h").exists() and lib.exists():
        return include, lib
    return None


def noise_built() -> bool:
    """Whether the plugin draws the controller noise in the step: the loaded library's build,
    else whether this numpy can build it."""
    if _loaded is not None:
        return _loaded_noise
    return npyrandom() is not None


def compiler() -> str | None:
    """The C compiler: ``$POSTURE_MJ_CC``, ``$CC``, else ``cc`` or ``gcc`` on the PATH."""
    for name in (os.environ.get(CC_ENV), os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_root() -> Path:
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "posture_mj" / "native"


def build_key(cc: str | None = None, noise: bool = True) -> str:
    """``<mujoco version>-<hash>`` of the source, the flags, the compiler's path and numpy's
    version and random library (whose ziggurat the plugin links; ``noise`` False: the build
    without it)."""
    import numpy

    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(CFLAGS).encode())
    h.update(str(cc or compiler()).encode())
    npy = npyrandom() if noise else None
    h.update(f"numpy {numpy.__version__} {npy}".encode())
    return f"{mujoco.__version__}-{h.hexdigest()[:16]}"


def library_path() -> Path:
    """Where this source's library for this mujoco lives in the cache (built or not): the
    loaded one, else the build with the in-step noise, else the one without it that
    replaced a failed build with it."""
    if _loaded is not None:
        return _loaded
    plain = cache_root() / build_key(noise=False) / LIBRARY
    if (plain.parent / "noise-build-failed").exists() and plain.exists():
        return plain
    return cache_root() / build_key() / LIBRARY


def is_built() -> bool:
    return library_path().exists()


def _compile(cc: str, target: Path, noise: bool = True) -> None:
    lib = mujoco_library()
    if lib is None:
        raise PostureError(f"no libmujoco.so.* next to {mujoco.__file__}")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=target.parent)
    os.close(fd)
    npy = npyrandom() if noise else None
    defs = ["-I", str(npy[0])] if npy else ["-DPOSTURE_MJ_NO_NOISE"]
    cmd = [cc, *CFLAGS, "-I", str(include_dir()), *defs, str(SOURCE), "-o", tmp,
           *([str(npy[1])] if npy else []), "-L", str(lib.parent), f"-l:{lib.name}", "-lm",
           "-Wl,-z,defs"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            err = (done.stderr or done.stdout).strip().splitlines()
            raise PostureError(f"{Path(cc).name} failed: {err[0] if err else done.returncode}")
        os.replace(tmp, target)  # atomic: others see the whole library or none
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _locked_compile(cc: str, target: Path, noise: bool) -> None:
    """Compile ``target`` unless another process has (under the folder's lock)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    import fcntl

    with open(target.parent / "build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process may be building it
        if not target.exists():
            print(f"posture-mj: building the native feedback plugin for mujoco "
                  f"{mujoco.__version__} with {Path(cc).name} -> {target}", file=sys.stderr)
            _compile(cc, target, noise)


def _build() -> tuple[Path, bool]:
    """The cached library and whether it draws the noise, compiled first when missing: with
    numpy's ziggurat when numpy has it, else (or when that build fails) without."""
    hv = header_version()
    if hv is None:
        raise PostureError(f"the mujoco wheel has no C headers ({include_dir()})")
    if hv != mujoco.mj_version():
        raise PostureError(f"mujoco {mujoco.mj_version()} does not match its headers ({hv})")
    cc = compiler()
    noisy = npyrandom() is not None
    with_noise = cache_root() / build_key(cc) / LIBRARY
    plain = cache_root() / build_key(cc, noise=False) / LIBRARY
    failed_mark = plain.parent / "noise-build-failed"
    if noisy and with_noise.exists():
        return with_noise, True
    if (not noisy or failed_mark.exists()) and plain.exists():
        return plain, False
    if cc is None:
        raise PostureError("no C compiler (cc, gcc, $CC or $POSTURE_MJ_CC) to build it")
    if noisy:
        try:
            _locked_compile(cc, with_noise, True)
            return with_noise, True
        except PostureError as exc:
            print(f"posture-mj: {exc}; building the plugin without the in-step noise (the "
                  "engine draws it)", file=sys.stderr)
            plain.parent.mkdir(parents=True, exist_ok=True)
            failed_mark.write_text(f"{exc}\n")
    _locked_compile(cc, plain, False)
    return plain, False


def ensure(require: bool = False) -> tuple[bool, str]:
    """Build (once per mujoco version and source) and load (once per process) the plugin:
    ``(True, "")`` or ``(False, reason)``; ``require`` raises the reason instead."""
    global _loaded, _loaded_noise, _failed
    with _lock:
        if _loaded is None and _failed is None:
            if os.environ.get(DISABLE_ENV, "").strip() in ("0", "off", "false"):
                _failed = f"disabled by {DISABLE_ENV}={os.environ[DISABLE_ENV]}"
            else:
                try:
                    path, noise = _build()
                    mujoco.mj_loadPluginLibrary(str(path))
                    _loaded, _loaded_noise = path, noise
                except (PostureError, OSError, subprocess.SubprocessError,
                        mujoco.FatalError) as exc:
                    _failed = str(exc)
        if _loaded is not None:
            return True, ""
    reason = f"native feedback plugin unavailable: {_failed}"
    if require:
        raise PostureError(reason)
    return False, reason


def loaded() -> Path | None:
    """The library registered in this process, if any."""
    return _loaded


__all__ = ["ensure", "is_built", "library_path", "loaded", "noise_built"]

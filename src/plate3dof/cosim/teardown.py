"""A clean process exit after pythonfmu FMUs ran in this process (issue 22).

pythonfmu 0.7.0's export library keeps its interpreter state in a static
`std::shared_ptr<PyState>` and resets that pointer a second time in a library destructor
function (`finalizePythonInterpreter`, run from the ELF fini array). On `dlclose` the order is
right (the destructor function first, then the C++ static destructors, which find the pointer
already empty). But the first pythonfmu binary a process loads defines libstdc++'s
STB_GNU_UNIQUE symbols for every later one, so glibc marks it NODELETE: `dlclose` leaves it
loaded and its teardown waits for `exit()`, which runs the C++ static destructors first (the
shared_ptr frees its 128-byte control block) and the fini arrays after (`_dl_fini`), so
`finalizePythonInterpreter` decrements the use count inside the freed block. Offset 8 of a
freed chunk is malloc's `bk` link when the chunk sits in a normal bin (a random key in the
thread cache), and a later `free` in another library's destructor (numpy's libgfortran closing
its units) that meets the chunk aborts with `corrupted double-linked list`. The rate depends on
the allocation history, about one run in a hundred for a Python script (docs/fmus.md).

The fix here runs each loaded pythonfmu binary's own unload step, `finalizePythonInterpreter`
(exported), while the process is still whole: it empties the static pointer (live instances
keep their own references, and a later fmi2Instantiate makes a new state), so neither exit
step has anything left to release. `release_pythonfmu_binaries()` does it for every pythonfmu
binary loaded in the process; importing this module registers it with `atexit` (Python's exit
handlers run before the C ones), and the project's master, SSP runner and `simulate_checked`
call it after freeing their instances. On other platforms it does nothing (on Windows the
DLL's detach code runs before its C++ destructors, the harmless order, not tried here;
pythonfmu 0.7.0 ships no macOS binary). Not for use inside an FMU's own interpreter (a C host's
pythonfmu worker thread): the FMU code (plate3dof's model, outputs, profiles) never imports it.
"""
from __future__ import annotations

import atexit
import ctypes
import sys
import threading
from typing import Any

RESET_SYMBOL = b"finalizePythonInterpreter"   # pythonfmu's unload step, exported (extern "C")
_FMI_SYMBOL = b"fmi2Instantiate"              # and an FMU: both must come from the same file
_LOCK = threading.Lock()


class _DlPhdrInfo(ctypes.Structure):
    _fields_ = [("dlpi_addr", ctypes.c_void_p), ("dlpi_name", ctypes.c_char_p),
                ("dlpi_phdr", ctypes.c_void_p), ("dlpi_phnum", ctypes.c_uint16)]


class _DlInfo(ctypes.Structure):
    _fields_ = [("dli_fname", ctypes.c_char_p), ("dli_fbase", ctypes.c_void_p),
                ("dli_sname", ctypes.c_char_p), ("dli_saddr", ctypes.c_void_p)]


_libc: Any = None


def _dl() -> Any:
    """The dl* functions with their C signatures, from the process's global scope (libc since
    glibc 2.34, libdl before, which CPython links)."""
    global _libc
    if _libc is None:
        lib = ctypes.CDLL(None)
        lib.dlopen.restype, lib.dlopen.argtypes = ctypes.c_void_p, [ctypes.c_char_p, ctypes.c_int]
        lib.dlsym.restype, lib.dlsym.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]
        lib.dlclose.restype, lib.dlclose.argtypes = ctypes.c_int, [ctypes.c_void_p]
        lib.dladdr.restype = ctypes.c_int
        lib.dladdr.argtypes = [ctypes.c_void_p, ctypes.POINTER(_DlInfo)]
        _libc = lib
    return _libc


def loaded_objects() -> list[tuple[bytes, int]]:
    """(file name, load address) of every shared object loaded in this process: the name as
    the loader holds it (the one it was opened by, also when the file was deleted since)."""
    found: list[tuple[bytes, int]] = []
    callback_t = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_DlPhdrInfo), ctypes.c_size_t,
                                  ctypes.c_void_p)

    def collect(info, _size, _data) -> int:
        if info.contents.dlpi_name:
            found.append((info.contents.dlpi_name, info.contents.dlpi_addr or 0))
        return 0

    dl_iterate_phdr = ctypes.CDLL(None).dl_iterate_phdr
    dl_iterate_phdr.restype = ctypes.c_int
    dl_iterate_phdr.argtypes = [callback_t, ctypes.c_void_p]
    dl_iterate_phdr(callback_t(collect), None)   # collected first: no dlopen under its lock
    return found


def _own_symbol(lib: Any, handle: int, name: bytes, symbol: bytes) -> int | None:
    """Address of `symbol` if the object opened as `name` defines it itself (dlsym also
    searches the object's dependencies)."""
    addr = lib.dlsym(handle, symbol)
    if not addr:
        return None
    info = _DlInfo()
    if not lib.dladdr(addr, ctypes.byref(info)) or info.dli_fname != name:
        return None
    return addr


def _each_pythonfmu_binary(action) -> list[str]:
    """Call action(address of its finalizePythonInterpreter) for every pythonfmu binary still
    loaded; their file names."""
    if not sys.platform.startswith("linux"):
        return []
    import os

    lib = _dl()
    done = []
    with _LOCK:
        for name, _base in loaded_objects():
            # RTLD_NOLOAD: a handle only if it is still loaded (matched by the name it was
            # opened by, so a deleted file is found too); it never loads anything
            handle = lib.dlopen(name, os.RTLD_NOLOAD | os.RTLD_LAZY)
            if not handle:
                continue
            try:
                reset = _own_symbol(lib, handle, name, RESET_SYMBOL)
                if reset and _own_symbol(lib, handle, name, _FMI_SYMBOL):
                    action(reset)
                    done.append(os.fsdecode(name))
            finally:
                lib.dlclose(handle)
    return done


def pythonfmu_binaries() -> list[str]:
    """File names of the pythonfmu FMU binaries loaded in this process now (after every
    instance was freed and fmpy released them, the first one loaded is still there)."""
    return _each_pythonfmu_binary(lambda reset: None)


def release_pythonfmu_binaries() -> list[str]:
    """Run `finalizePythonInterpreter` of every pythonfmu binary loaded in this process, so the
    process exit does not release pythonfmu's state a second time (the module docstring).
    Safe with instances still alive and with binaries used again afterwards (the next
    fmi2Instantiate makes a new state). Returns the file names of the binaries it found."""
    return _each_pythonfmu_binary(lambda reset: ctypes.CFUNCTYPE(None)(reset)())


atexit.register(release_pythonfmu_binaries)

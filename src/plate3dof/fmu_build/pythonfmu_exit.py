"""The exit fix in the pythonfmu FMUs' Linux binary (issue 34 item 13; the defect: issue 22,
docs/native_hosts.md "The pythonfmu plate FMU's exit crash").

pythonfmu 0.7.0's export library (the binary every pythonfmu FMU ships, renamed) keeps its
interpreter state in a static `std::shared_ptr<PyState> pyState` and empties it twice: in the
C++ static destructor (registered with `__cxa_atexit`) and in a library destructor function
(`onLibraryUnload`, `__attribute__((destructor))`, an entry of the ELF fini array, which calls
the exported `finalizePythonInterpreter`: `pyState = nullptr`). On `dlclose` the fini array
runs first (it frees the state), then the static destructor finds the pointer empty. But at
process `exit()` the order is the other way round (the `__cxa_atexit` handlers first, the fini
arrays in `_dl_fini` after), and the first pythonfmu binary a process loads stays loaded until
then (glibc marks it NODELETE: it defines libstdc++'s unique symbols for the later ones). So
`finalizePythonInterpreter` decrements a use count inside the 128-byte block the static
destructor has just freed: a write into malloc's free lists, and now and then an abort at exit
(`corrupted double-linked list`) in whatever frees memory next.

The fix: drop `onLibraryUnload` from the fini array. The static destructor alone then releases
the state exactly once, at `dlclose` (through `__cxa_finalize`, the fini array's other entry)
and at `exit()` alike, the same release the destructor function did on `dlclose`. In the ELF
this is one number, DT_FINI_ARRAYSZ, 16 -> 8: `onLibraryUnload` is the array's last entry (the
linker puts crtstuff's `__do_global_dtors_aux` first), so the loader no longer calls it.
`finalizePythonInterpreter` stays exported (plate3dof.cosim.teardown still calls it, now
harmlessly). fix_exit checks all of this in the binary itself (the entry's relocation and the
symbol it resolves to) and refuses a binary laid out otherwise, so a newer pythonfmu (fixed
upstream, or built differently) is never patched blindly.
"""
from __future__ import annotations

import struct

DESTRUCTOR = b"_ZN12_GLOBAL__N_115onLibraryUnloadEv"   # pythonfmu's onLibraryUnload (anonymous namespace)

_DT_NULL, _DT_RELA, _DT_RELASZ, _DT_FINI_ARRAY, _DT_FINI_ARRAYSZ = 0, 7, 8, 26, 28
_PT_DYNAMIC, _SHT_SYMTAB, _R_X86_64_RELATIVE = 2, 2, 8


class ExitFixError(ValueError):
    """The binary is not the pythonfmu 0.7.0 layout fix_exit knows."""


def _elf(data: bytes):
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1 or \
            struct.unpack_from("<H", data, 18)[0] != 62:
        raise ExitFixError("not a little-endian x86-64 ELF file")
    phoff, shoff = struct.unpack_from("<QQ", data, 32)
    phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", data, 54)
    return phoff, phentsize, phnum, shoff, shentsize, shnum


def _dynamic(data: bytes) -> list[tuple[int, int, int]]:
    """(file offset, tag, value) of every entry of the dynamic section."""
    phoff, phentsize, phnum, *_ = _elf(data)
    for i in range(phnum):
        p_type, _flags, p_offset, _va, _pa, p_filesz = struct.unpack_from(
            "<IIQQQQ", data, phoff + i * phentsize)
        if p_type == _PT_DYNAMIC:
            out = []
            for off in range(p_offset, p_offset + p_filesz, 16):
                tag, val = struct.unpack_from("<qQ", data, off)
                out.append((off, tag, val))
                if tag == _DT_NULL:
                    break
            return out
    raise ExitFixError("no dynamic section")


def _vaddr_to_offset(data: bytes, vaddr: int) -> int:
    phoff, phentsize, phnum, *_ = _elf(data)
    for i in range(phnum):
        p_type, _f, p_offset, p_vaddr, _pa, p_filesz = struct.unpack_from(
            "<IIQQQQ", data, phoff + i * phentsize)
        if p_type == 1 and p_vaddr <= vaddr < p_vaddr + p_filesz:   # PT_LOAD
            return p_offset + vaddr - p_vaddr
    raise ExitFixError(f"address {vaddr:#x} is in no loaded segment")


def _symbols(data: bytes) -> dict[int, list[bytes]]:
    """Function address -> names, from the full symbol table (.symtab; pythonfmu's binary is
    not stripped)."""
    *_, shoff, shentsize, shnum = _elf(data)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    out: dict[int, list[bytes]] = {}
    for sh in sections:
        if sh[1] != _SHT_SYMTAB:
            continue
        strtab = sections[sh[6]]
        for off in range(sh[4], sh[4] + sh[5], 24):
            st_name, _info, _other, _shndx, st_value, _size = struct.unpack_from("<IBBHQQ", data, off)
            start = strtab[4] + st_name
            name = data[start:data.index(b"\0", start)]
            out.setdefault(st_value, []).append(name)
    if not out:
        raise ExitFixError("no symbol table")
    return out


def fini_functions(data: bytes) -> list[list[bytes]]:
    """The fini array as the loader runs it (in reverse order of this list): for each entry
    the names of the function it points to (the array is filled by R_X86_64_RELATIVE
    relocations: the function's address is the addend)."""
    dyn = {tag: val for _off, tag, val in _dynamic(data)}
    if _DT_FINI_ARRAY not in dyn:
        return []
    start, size = dyn[_DT_FINI_ARRAY], dyn.get(_DT_FINI_ARRAYSZ, 0)
    relocs = {}
    rela, relasz = dyn.get(_DT_RELA), dyn.get(_DT_RELASZ, 0)
    if rela is not None:
        base = _vaddr_to_offset(data, rela)
        for off in range(base, base + relasz, 24):
            r_offset, r_info, r_addend = struct.unpack_from("<QQq", data, off)
            if r_info & 0xffffffff == _R_X86_64_RELATIVE:
                relocs[r_offset] = r_addend
    symbols = _symbols(data)
    out = []
    for slot in range(start, start + size, 8):
        target = relocs.get(slot)
        if target is None:   # not relocated: the address is stored in place
            target = struct.unpack_from("<Q", data, _vaddr_to_offset(data, slot))[0]
        out.append(symbols.get(target, [f"{target:#x}".encode()]))
    return out


def fix_exit(data: bytes) -> bytes:
    """The pythonfmu Linux binary without `onLibraryUnload` in its fini array (the module
    docstring); a binary already without it is returned as it is. ExitFixError when the
    destructor function is there but not as the array's last entry."""
    entries = fini_functions(data)
    hits = [i for i, names in enumerate(entries) if DESTRUCTOR in names]
    if not hits:
        return data
    if hits != [len(entries) - 1]:
        raise ExitFixError(f"onLibraryUnload is entry {hits} of the fini array's {len(entries)}, "
                           "not the last one: this pythonfmu binary is not the layout fixed here")
    for off, tag, val in _dynamic(data):
        if tag == _DT_FINI_ARRAYSZ:
            out = bytearray(data)
            struct.pack_into("<qQ", out, off, tag, val - 8)
            return bytes(out)
    raise ExitFixError("no DT_FINI_ARRAYSZ entry")

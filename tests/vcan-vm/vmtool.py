#!/usr/bin/env python3
"""Host-side helpers for tests/vcan-vm/run.sh (standard library only).

Subcommands:
  executables JSON_FILE
      Print the `executable` of every compiler-artifact in a `cargo --message-format=json` log,
      one per line, as "test PATH" for test harnesses and "bin PATH" for the rest (build scripts
      excluded). `cargo test --test X` also builds the package's binaries, for CARGO_BIN_EXE_*.
  kernel-prepare EXTRACTED_DEB_DIR OUT_DIR MODULE...
      From a `dpkg -x` tree of a Debian linux-image package: copy vmlinuz to OUT_DIR/vmlinuz,
      resolve MODULE... and their dependencies (the modules' own `depends=` modinfo), decompress
      them to OUT_DIR/modules/, and write OUT_DIR/modules/load-order (one file name a line,
      dependencies first) and OUT_DIR/kernel-release. When vmlinuz holds an ELF kernel with a PVH
      entry note, also write it, decompressed, to OUT_DIR/vmlinux: QEMU boots that directly, which
      skips the kernel's self-decompression (several seconds under TCG emulation).
  python-tree ROOT ELF_LIST ENTRY...
      Copy into ROOT, at their host paths, the python3 that runs this script and the modules
      that importing every ENTRY loads in it (a fresh `python3 -S` with the site-packages on
      sys.path, so no .pth file of the host runs): ENTRY is a module name (`can.interfaces.
      socketcan`), a script path ending in .py (executed as a module, not as __main__), or
      -MODULE, a module left out: importing it fails in the probe as in the guest, so only
      what imports it optionally may. Sources go in compiled (sourceless .pyc where the .py
      was), extension modules, the interpreter and the libraries of its prefix stripped;
      /usr/bin/python3 links to the interpreter. ELF_LIST gets the ELF files written (paths
      in ROOT), for their system libraries.
"""

import gzip
import json
import py_compile
import lzma
import os
import shutil
import struct
import subprocess
import sys
import zlib


def fail(msg):
    print(f"vcan-vm: error: {msg}", file=sys.stderr)
    sys.exit(2)


def executables(json_file):
    with open(json_file, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line.startswith("{"):
                continue
            msg = json.loads(line)
            if msg.get("reason") != "compiler-artifact":
                continue
            exe = msg.get("executable")
            if not exe or "custom-build" in msg.get("target", {}).get("kind", []):
                continue
            print("test" if msg.get("profile", {}).get("test") else "bin", exe)


def read_module(path):
    """Return the raw ELF bytes of a kernel module, decompressing .xz/.gz/.zst."""
    if path.endswith(".xz"):
        return lzma.open(path).read()
    if path.endswith(".gz"):
        return gzip.open(path).read()
    if path.endswith(".zst"):
        if shutil.which("zstd") is None:
            fail(f"{path} is zstd-compressed and the zstd tool is missing (apt-get install zstd)")
        return subprocess.run(["zstd", "-dc", path], check=True, capture_output=True).stdout
    with open(path, "rb") as f:
        return f.read()


def modinfo(elf):
    """Parse the .modinfo section of a 64-bit little-endian ELF module into {key: [values]}."""
    if elf[:4] != b"\x7fELF" or elf[4] != 2 or elf[5] != 1:
        fail("kernel module is not a 64-bit little-endian ELF file")
    e_shoff = struct.unpack_from("<Q", elf, 0x28)[0]
    e_shentsize, e_shnum, e_shstrndx = struct.unpack_from("<HHH", elf, 0x3A)

    def section(i):
        off = e_shoff + i * e_shentsize
        name, _typ, _flags, _addr, offset, size = struct.unpack_from("<IIQQQQ", elf, off)
        return name, offset, size

    _, str_off, str_size = section(e_shstrndx)
    names = elf[str_off : str_off + str_size]
    info = {}
    for i in range(e_shnum):
        name_off, offset, size = section(i)
        name = names[name_off : names.index(b"\0", name_off)]
        if name != b".modinfo":
            continue
        for entry in elf[offset : offset + size].split(b"\0"):
            if b"=" in entry:
                key, _, value = entry.decode("utf-8", "replace").partition("=")
                info.setdefault(key, []).append(value)
    return info


def pvh_vmlinux(vmlinuz):
    """The decompressed ELF kernel inside a bzImage if it has a PVH entry point, else None."""
    candidates = []
    xz = vmlinuz.find(b"\xfd7zXZ\x00")
    if xz >= 0:
        candidates.append(("xz", xz))
    gz = vmlinuz.find(b"\x1f\x8b\x08")
    if gz >= 0:
        candidates.append(("gz", gz))
    zst = vmlinuz.find(b"\x28\xb5\x2f\xfd")
    if zst >= 0 and shutil.which("zstd"):
        candidates.append(("zst", zst))
    for kind, off in sorted(candidates, key=lambda c: c[1]):
        try:
            if kind == "xz":
                elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(vmlinuz[off:])
            elif kind == "gz":
                elf = zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(vmlinuz[off:])
            else:
                elf = subprocess.run(
                    ["zstd", "-dcq"], input=vmlinuz[off:], capture_output=True, check=False
                ).stdout
        except (lzma.LZMAError, zlib.error, OSError, ValueError):
            continue
        if elf[:4] == b"\x7fELF" and has_pvh_note(elf):
            return elf
    return None


def has_pvh_note(elf):
    """True if a PT_NOTE segment holds Xen's XEN_ELFNOTE_PHYS32_ENTRY (18), QEMU's PVH entry."""
    if elf[4] != 2 or elf[5] != 1:
        return False
    e_phoff = struct.unpack_from("<Q", elf, 0x20)[0]
    e_phentsize, e_phnum = struct.unpack_from("<HH", elf, 0x36)
    for i in range(e_phnum):
        p_type, _flags, p_offset, _va, _pa, p_filesz = struct.unpack_from(
            "<IIQQQQ", elf, e_phoff + i * e_phentsize
        )
        if p_type != 4:  # PT_NOTE
            continue
        pos, end = p_offset, p_offset + p_filesz
        while pos + 12 <= end:
            namesz, descsz, typ = struct.unpack_from("<III", elf, pos)
            name = elf[pos + 12 : pos + 12 + namesz].rstrip(b"\0")
            if name == b"Xen" and typ == 18:
                return True
            pos += 12 + ((namesz + 3) & ~3) + ((descsz + 3) & ~3)
    return False


def norm(name):
    return name.replace("-", "_")


def module_name(filename):
    base = os.path.basename(filename)
    for suffix in (".xz", ".gz", ".zst"):
        if base.endswith(suffix):
            base = base[: -len(suffix)]
    return base[:-3] if base.endswith(".ko") else None


def kernel_prepare(tree, out, wanted):
    boot = os.path.join(tree, "boot")
    vmlinuz = sorted(f for f in os.listdir(boot) if f.startswith("vmlinuz-")) if os.path.isdir(boot) else []
    if len(vmlinuz) != 1:
        fail(f"expected one boot/vmlinuz-* in the kernel package, found {vmlinuz}")
    release = vmlinuz[0][len("vmlinuz-") :]
    moddir = None
    for cand in ("lib/modules", "usr/lib/modules"):
        d = os.path.join(tree, cand, release)
        if os.path.isdir(d):
            moddir = d
    if moddir is None:
        fail(f"no lib/modules/{release} in the kernel package")

    files = {}
    for root, _dirs, names in os.walk(moddir):
        for n in names:
            m = module_name(n)
            if m:
                files[norm(m)] = os.path.join(root, n)
    builtin = set()
    bpath = os.path.join(moddir, "modules.builtin")
    if os.path.exists(bpath):
        with open(bpath, encoding="utf-8") as f:
            builtin = {norm(module_name(l.strip()) or "") for l in f}

    os.makedirs(os.path.join(out, "modules"), exist_ok=True)
    order, seen, stack = [], set(), []

    def visit(name):
        key = norm(name)
        if key in seen:
            return
        if key in stack:
            fail(f"module dependency cycle: {' -> '.join(stack + [key])}")
        if key not in files:
            if key in builtin:
                print(f"vcan-vm: module {name} is built into {release}; nothing to load")
                seen.add(key)
                return
            fail(f"module {name} not found in the kernel package {release}")
        stack.append(key)
        elf = read_module(files[key])
        info = modinfo(elf)
        for dep in ",".join(info.get("depends", [""])).split(","):
            if dep:
                visit(dep)
        stack.pop()
        seen.add(key)
        fname = module_name(files[key]) + ".ko"
        with open(os.path.join(out, "modules", fname), "wb") as f:
            f.write(elf)
        rel = os.path.relpath(files[key], moddir)
        print(f"vcan-vm: module {rel} (depends: {','.join(info.get('depends', ['']))  or '-'})")
        order.append(fname)

    for w in wanted:
        visit(w)
    with open(os.path.join(out, "modules", "load-order"), "w", encoding="utf-8") as f:
        f.write("".join(m + "\n" for m in order))
    shutil.copyfile(os.path.join(boot, vmlinuz[0]), os.path.join(out, "vmlinuz"))
    with open(os.path.join(boot, vmlinuz[0]), "rb") as f:
        elf = pvh_vmlinux(f.read())
    if elf is not None:
        with open(os.path.join(out, "vmlinux"), "wb") as f:
            f.write(elf)
        print(f"vcan-vm: vmlinuz holds a PVH-bootable ELF kernel; wrote vmlinux ({len(elf) >> 20} MiB)")
    else:
        print("vcan-vm: vmlinuz has no PVH-bootable ELF inside; booting the bzImage")
    with open(os.path.join(out, "kernel-release"), "w", encoding="utf-8") as f:
        f.write(release + "\n")


# Runs in a fresh `python3 -S`: imports the entries (argv) and prints, as JSON, the interpreter,
# its prefix and the file of every module loaded.
PYTHON_PROBE = r"""
import importlib, importlib.abc, importlib.util, json, os, site, sys
entries = sys.argv[1:]
blocked = {e[1:] for e in entries if e.startswith("-")}

class LeftOut(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name in blocked or name.split(".")[0] in blocked:
            raise ModuleNotFoundError(f"No module named {name!r} (left out of the VM)", name=name)
        return None

sys.meta_path.insert(0, LeftOut())
sys.path.extend(site.getsitepackages())
for n, e in enumerate(entries):
    if e.startswith("-"):
        continue
    if e.endswith(".py"):
        spec = importlib.util.spec_from_file_location(f"_vm_probe_{n}", e)
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
    else:
        importlib.import_module(e)
files = {getattr(m, "__file__", None) for m in list(sys.modules.values())}
files = sorted(os.path.realpath(f) for f in files if f and os.path.isfile(f))
print(json.dumps({"executable": os.path.realpath(sys.executable), "prefix": sys.prefix,
                  "files": [f for f in files if f.startswith(sys.prefix + "/")]}))
"""


def strip_to(src, dest):
    os.makedirs(os.path.dirname(dest), exist_ok=True)
    subprocess.run(["strip", "--strip-all", "-o", dest, src], check=True)
    shutil.copymode(src, dest)


def prefix_libs(elf, prefix):
    """The shared libraries ldd lists for `elf` that live under `prefix` (libpython)."""
    out = subprocess.run(["ldd", elf], capture_output=True, text=True, check=False).stdout
    return {
        os.path.realpath(p[2])
        for p in (line.split() for line in out.splitlines())
        if len(p) >= 3 and p[1] == "=>" and os.path.realpath(p[2]).startswith(prefix + "/")
    }


def python_tree(root, elf_list, entries):
    probe = subprocess.run(
        [sys.executable, "-S", "-c", PYTHON_PROBE, *entries], capture_output=True, text=True, check=False
    )
    if probe.returncode != 0:
        sys.stderr.write(probe.stderr)
        fail(
            f"{sys.executable} cannot import the python entries {' '.join(entries)} (above); "
            "python-canopen and python-can: python3 -m pip install canopen"
        )
    found = json.loads(probe.stdout)
    prefix, exe = found["prefix"], found["executable"]
    elves, libs = [exe], prefix_libs(exe, prefix)
    compiled = 0
    for f in found["files"]:
        dest = root + f
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        if f.endswith(".py"):
            # a sourceless .pyc where the .py was: imported without the source
            py_compile.compile(f, cfile=dest + "c", dfile=f, doraise=True)
            compiled += 1
        elif f.endswith(".so"):
            elves.append(f)
            libs |= prefix_libs(f, prefix)
        else:
            shutil.copy2(f, dest)
    for f in sorted(libs) + elves:
        strip_to(f, root + f)
    link = os.path.join(root, "usr/bin/python3")
    os.makedirs(os.path.dirname(link), exist_ok=True)
    os.symlink(exe, link)
    with open(elf_list, "w", encoding="utf-8") as f:
        f.write("".join(root + e + "\n" for e in sorted(libs) + elves))
    size = sum(os.path.getsize(os.path.join(d, n)) for d, _, ns in os.walk(root + prefix) for n in ns)
    print(
        f"vcan-vm:   python: {exe} with {compiled} modules compiled, {len(elves) - 1} extension "
        f"modules, {len(libs)} libraries of {prefix}: {size / 1048576:.1f} MiB"
    )


def main(argv):
    if len(argv) >= 2 and argv[1] == "executables" and len(argv) == 3:
        executables(argv[2])
    elif len(argv) >= 4 and argv[1] == "kernel-prepare":
        kernel_prepare(argv[2], argv[3], argv[4:])
    elif len(argv) >= 5 and argv[1] == "python-tree":
        python_tree(argv[2], argv[3], argv[4:])
    else:
        fail(__doc__)


if __name__ == "__main__":
    main(sys.argv)

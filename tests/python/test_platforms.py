"""The FMUs load where users are: the Linux libraries that ``ipc bundle`` packs need no glibc
symbol version above the baseline (2.17), and each FMU's documentation/ tells a user who has
only the .fmu how to wire and run it.

The versions a library needs are read from its ELF ``.gnu.version_r`` section (what
``objdump -T`` / ``readelf -V`` show), parsed here without binutils; where objdump is installed
the two are compared.
"""

from __future__ import annotations

import html.parser
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zipfile

import pytest

GLIBC_BASELINE = (2, 17)
SHT_GNU_VERNEED = 0x6FFFFFFE


def needed_versions(elf: bytes) -> set[tuple[str, str]]:
    """{(library, version name)} of an ELF64 little-endian file's version needs."""
    assert elf[:4] == b"\x7fELF", "not an ELF file"
    assert elf[4:6] == b"\x02\x01", "only ELF64 little endian is read"
    shoff, = struct.unpack_from("<Q", elf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", elf, 0x3A)

    def section(i):
        # sh_type, sh_offset, sh_size, sh_link, sh_info
        return (struct.unpack_from("<I", elf, shoff + i * shentsize + 4)[0],
                *struct.unpack_from("<QQ", elf, shoff + i * shentsize + 0x18),
                *struct.unpack_from("<II", elf, shoff + i * shentsize + 0x28))

    def string(table_offset, index):
        start = table_offset + index
        return elf[start:elf.index(b"\0", start)].decode()

    found = set()
    for i in range(shnum):
        kind, offset, _size, link, count = section(i)
        if kind != SHT_GNU_VERNEED:
            continue
        strtab = section(link)[1]
        entry = offset
        for _ in range(count):  # Elf64_Verneed: version, cnt, file, aux, next
            _version, cnt, file, aux, nxt = struct.unpack_from("<HHIII", elf, entry)
            vernaux = entry + aux
            for _ in range(cnt):  # Elf64_Vernaux: hash, flags, other, name, next
                _hash, _flags, _other, name, vnext = struct.unpack_from("<IHHII", elf, vernaux)
                found.add((string(strtab, file), string(strtab, name)))
                vernaux += vnext
            entry += nxt
    return found


def glibc_versions(needs) -> list[tuple[int, ...]]:
    return sorted(tuple(int(x) for x in v[len("GLIBC_"):].split("."))
                  for _lib, v in needs if re.fullmatch(r"GLIBC_\d+(\.\d+)*", v))


def above_baseline(needs) -> list[str]:
    return [".".join(map(str, v)) for v in glibc_versions(needs) if v > GLIBC_BASELINE]


def linux_libraries(fmu):
    with zipfile.ZipFile(fmu) as z:
        libs = {n: z.read(n) for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")}
    assert libs, f"{fmu.name} has no binaries/linux64/*.so"
    return libs


@pytest.fixture(scope="module", params=["plant", "controller"])
def fmu(request, plant_fmu, controller_fmu):
    return {"plant": plant_fmu, "controller": controller_fmu}[request.param]


def test_linux_libraries_need_no_glibc_above_the_baseline(fmu):
    for name, elf in linux_libraries(fmu).items():
        needs = needed_versions(elf)
        assert glibc_versions(needs), f"{fmu.name}:{name}: no GLIBC version needs found (parser broken?)"
        too_new = above_baseline(needs)
        assert not too_new, (
            f"{fmu.name}:{name} needs GLIBC_{', GLIBC_'.join(too_new)}, above the baseline "
            f"{'.'.join(map(str, GLIBC_BASELINE))}: it would not load on older Linux distributions. "
            f"Build the FMUs with `ipc bundle` (cargo-zigbuild, installed by scripts/setup.sh), not --native")
        # Only the C runtime: anything else would have to be on the user's machine too.
        libs = {lib for lib, _ in needs}
        assert libs <= {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1",
                        "libgcc_s.so.1", "ld-linux-x86-64.so.2"}, f"{fmu.name}:{name} needs {sorted(libs)}"


def test_parser_agrees_with_objdump(fmu):
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump (binutils) is not installed: nothing to compare the parser with")
    for name, elf in linux_libraries(fmu).items():
        with tempfile.NamedTemporaryFile(suffix=".so") as f:
            f.write(elf)
            f.flush()
            out = subprocess.run([objdump, "-T", f.name], check=True, capture_output=True, text=True).stdout
        listed = set(re.findall(r"\b(GLIBC_[0-9.]+)\b", out))
        assert listed == {v for _, v in needed_versions(elf) if v.startswith("GLIBC_")}, name


def test_the_check_sees_a_library_built_for_a_newer_glibc():
    """The same check on this Python interpreter, linked against the host's glibc, reports it
    (so a native build of the FMUs would fail the test above)."""
    host = os.confstr("CS_GNU_LIBC_VERSION") or ""
    m = re.fullmatch(r"glibc (\d+)\.(\d+)", host)
    if not m or (int(m[1]), int(m[2])) <= (2, 34):
        pytest.skip(f"host C library is {host!r}; the check needs a host glibc newer than 2.34 to compare with")
    with open(os.path.realpath(sys.executable), "rb") as f:
        elf = f.read()
    needs = needed_versions(elf)
    assert above_baseline(needs), sorted(needs)


# --------------------------------------------------------------------------
# documentation/ inside the FMUs
# --------------------------------------------------------------------------

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class Structure(html.parser.HTMLParser):
    """Checks that every element is closed in order, and collects text and links."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.text, self.links, self.tags = [], [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "a" and dict(attrs).get("href"):
            self.links.append(dict(attrs)["href"])
        if tag not in VOID:
            self.stack.append((tag, self.getpos()))

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1][0] != tag:
            self.errors.append(f"</{tag}> at {self.getpos()} closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse_page(text: str, where: str) -> Structure:
    assert text.lstrip().lower().startswith("<!doctype html>"), f"{where}: no <!DOCTYPE html>"
    p = Structure()
    p.feed(text)
    p.close()
    assert not p.errors, f"{where}: {p.errors[:5]}"
    assert not p.stack, f"{where}: unclosed {p.stack[:5]}"
    assert p.tags[:3] == ["html", "head", "meta"] and "title" in p.tags and "body" in p.tags, f"{where}: {p.tags[:6]}"
    return p


def documentation(fmu):
    with zipfile.ZipFile(fmu) as z:
        return {n[len("documentation/"):]: z.read(n).decode("utf-8")
                for n in z.namelist() if n.startswith("documentation/") and not n.endswith("/")}


def test_documentation_tells_the_wiring_cases_step_and_platforms(fmu):
    pages = documentation(fmu)
    assert "index.html" in pages, f"{fmu.name} has no documentation/index.html: {sorted(pages)}"
    page = parse_page(pages["index.html"], f"{fmu.name}:documentation/index.html")
    text = " ".join(" ".join(page.text).split())
    for wire in ("plant.x_meas controller.x", "plant.theta_meas controller.theta", "controller.F plant.F"):
        assert wire in text, f"{fmu.name}: wiring {wire!r} not in the page"
    assert "Do not wire plant.x to controller.x" in text
    assert "plant.x0 = 0.7 m" in text and "(8.0000 deg)" in text and "plant.x0 = 0.7 m, plant.theta0 = 8 deg" in text
    for case in ("nominal", "noise", "friction", "length"):
        assert re.search(rf"\b{case}\b", text), case
    assert "plant.x_noise_amplitude = 0.003 m" in text and "plant.pendulum_length = 0.5 m" in text
    assert "Recommended communication step 0.001 s" in text
    assert re.search(r"binaries/linux64/ ?: x86-64 Linux with glibc 2\.17 or newer", text), text[-3000:]
    for link in page.links:
        if not re.match(r"[a-z]+:", link):
            assert link.split("#")[0] in pages, f"{fmu.name}: link {link} has no page in documentation/"


def test_controller_documentation_has_the_rig_protocol(controller_fmu):
    pages = documentation(controller_fmu)
    assert "protocol.html" in pages, sorted(pages)
    index = parse_page(pages["index.html"], "index.html")
    assert "protocol.html" in index.links
    page = parse_page(pages["protocol.html"], "documentation/protocol.html")
    text = " ".join(page.text)
    assert "IPC rig protocol, versions 1 and 2" in text and "Command frame" in text and "sample_after_us" in text
    assert "table" in page.tags and "|---" not in pages["protocol.html"]

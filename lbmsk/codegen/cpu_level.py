"""The instruction-set level of this machine, as C compiler flags for the generated-C runs.

Portable x86-64 code (SSE2 only) leaves about 12 % of the compiled forward simulation's speed
unused on every x86-64 CPU since 2013-2015 (Haswell, Excavator, Zen), which implement the
``x86-64-v3`` micro-architecture level (AVX2, FMA, BMI1/2, ...): 1 s at 1 kHz went from 8.9 to
8.0 ms with ``-march=x86-64-v3`` (benchmarks/README.md). A named level, not ``-march=native``,
so that two machines with the same level share a cached library, and the level is part of the
flags, which name the library in its cache (:func:`lbmsk.codegen.export.cached_library`): a cache
shared with an older machine never hands it code it cannot run.

The values do not change: the generated C is compiled with ``-std=c89``, where GCC and Clang do not
contract ``a * b + c`` into a fused multiply-add, so every operation still rounds as before
(tests/unit/codegen/test_compiled_forward.py compares the two builds bit for bit).
"""

from __future__ import annotations

import functools
import platform
import subprocess
from collections.abc import Iterable
from pathlib import Path

# /proc/cpuinfo names of the features that x86-64-v3 adds to v1 (v2's and v3's lists of the x86-64
# psABI; LZCNT is reported as "abm", LAHF/SAHF as "lahf_lm").
X86_64_V3_FEATURES = frozenset({
    "cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3",  # v2
    "avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave",  # v3
})
V3_FLAG = "-march=x86-64-v3"


def supports_x86_64_v3(cpuinfo_flags: Iterable[str]) -> bool:
    """Whether a CPU with these /proc/cpuinfo ``flags`` runs x86-64-v3 code."""
    return X86_64_V3_FEATURES <= set(cpuinfo_flags)


def _cpuinfo_flags(path: Path = Path("/proc/cpuinfo")) -> set[str]:
    """The feature flags common to every CPU listed in ``path`` (empty if it cannot be read)."""
    try:
        text = path.read_text(encoding="ascii", errors="replace")
    except OSError:
        return set()
    per_cpu = [set(line.split(":", 1)[1].split()) for line in text.splitlines()
               if line.startswith("flags") and ":" in line]
    return set.intersection(*per_cpu) if per_cpu else set()


def _compiler_accepts(command: tuple[str, ...], flag: str) -> bool:
    """Whether the compiler builds an empty file with ``flag`` (GCC >= 11 and Clang >= 12 know the levels)."""
    try:
        done = subprocess.run([*command, flag, "-x", "c", "-c", "-o", "/dev/null", "-"], input="", capture_output=True,
                              text=True, check=False, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


@functools.cache
def host_level_flags(compiler: tuple[str, ...]) -> tuple[str, ...]:
    """``("-march=x86-64-v3",)`` when this machine is Linux on x86-64 with every v3 feature and
    ``compiler`` (its command, e.g. ``("cc",)``) accepts the flag; else ``()`` (portable code)."""
    if platform.system() != "Linux" or platform.machine().lower() not in ("x86_64", "amd64"):
        return ()
    if not supports_x86_64_v3(_cpuinfo_flags()):
        return ()
    return (V3_FLAG,) if _compiler_accepts(compiler, V3_FLAG) else ()

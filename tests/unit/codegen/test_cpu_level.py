"""The instruction-set level chosen for the generated C (lbmsk.codegen.cpu_level): chosen only when
every feature of x86-64-v3 is present on every CPU, and a build with it gives the same numbers as the
portable build, bit for bit."""

from __future__ import annotations

import shutil
import warnings

import numpy as np
import pytest

from lbmsk.codegen.cpu_level import V3_FLAG, X86_64_V3_FEATURES, _cpuinfo_flags, host_level_flags, supports_x86_64_v3

# A Haswell's flags line (abridged to what matters and some that do not).
HASWELL = ("fpu vme de pse tsc msr pae mce cx8 apic sep mtrr pge mca cmov pat pse36 clflush mmx fxsr sse sse2 ss ht "
           "syscall nx pdpe1gb rdtscp lm constant_tsc rep_good nopl xtopology cpuid pni pclmulqdq ssse3 fma cx16 pcid "
           "sse4_1 sse4_2 x2apic movbe popcnt aes xsave avx f16c rdrand hypervisor lahf_lm abm fsgsbase bmi1 avx2 "
           "smep bmi2 erms invpcid xsaveopt").split()


def test_v3_needs_every_feature():
    assert supports_x86_64_v3(HASWELL)
    for feature in sorted(X86_64_V3_FEATURES):
        assert not supports_x86_64_v3([f for f in HASWELL if f != feature]), feature
    # an Ivy Bridge: AVX but no AVX2, FMA, BMI
    assert not supports_x86_64_v3([f for f in HASWELL if f not in ("avx2", "fma", "bmi1", "bmi2", "movbe", "abm")])


def test_cpuinfo_flags_are_those_every_cpu_has(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(f"processor\t: 0\nflags\t\t: {' '.join(HASWELL)}\n\n"
                       f"processor\t: 1\nflags\t\t: {' '.join(f for f in HASWELL if f != 'avx2')}\n\n")
    flags = _cpuinfo_flags(cpuinfo)
    assert "avx2" not in flags and "fma" in flags
    assert not supports_x86_64_v3(flags)
    assert _cpuinfo_flags(tmp_path / "absent") == set()


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")
def test_level_build_gives_the_portable_numbers(tmp_path):
    cs = pytest.importorskip("casadi")  # noqa: F841
    if host_level_flags(("cc",)) != (V3_FLAG,):
        pytest.skip("this machine or compiler has no x86-64-v3: only the portable build exists")
    from lbmsk.codegen.compiled_forward import compiled_excitation_rk4
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject
    from lbmsk.muscle.parameters import mtg_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = Subject("male", 30, 1.75, 70.0)
        model, params = build_model(subject), mtg_parameters(subject)
    base = ("-O1", "-std=c89")
    rng = np.random.default_rng(8)
    n = 50
    u3 = rng.uniform(0.0, 0.8, (n, 84))
    x0 = np.concatenate([rng.normal(size=20) * 0.2, rng.normal(size=20) * 0.5, rng.uniform(0.0, 0.5, 28)])
    portable = compiled_excitation_rk4(model.skeleton, params, 1e-3, n, cache_dir=tmp_path, flags=base)
    level = compiled_excitation_rk4(model.skeleton, params, 1e-3, n, cache_dir=tmp_path, flags=base + (V3_FLAG,))
    assert portable.library != level.library  # the level names its own library in the cache
    x_portable, x_level = portable.run(x0, u3), level.run(x0, u3)
    assert np.abs(x_portable[-1, :20] - x0[:20]).max() > 1e-2  # it moved
    assert np.array_equal(x_portable.view(np.int64), x_level.view(np.int64))
    # Fused multiply-adds (allowed outside ISO C) would round differently: the comparison sees it.
    fused = compiled_excitation_rk4(model.skeleton, params, 1e-3, n, cache_dir=tmp_path,
                                    flags=("-O2", "-std=gnu99", V3_FLAG, "-ffp-contract=fast"))
    assert not np.array_equal(fused.run(x0, u3), x_portable)

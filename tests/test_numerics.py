"""The test run uses the numerics the CLI uses (handsim.numerics pinned before NumPy
loads): pyproject's pytest addopts load handsim.numerics as an early plugin, before
any other plugin can import NumPy with the machine's own kernels."""

from __future__ import annotations

from handsim import numerics


def test_the_test_process_runs_with_the_pinned_numerics():
    info = numerics.info()
    assert info["pinned"], info
    for name, value in numerics.settings().items():
        assert info["environment"][name] == value, (name, info["environment"])


def test_settings_follow_the_cpu_flags():
    avx512 = numerics.settings({"avx2", "fma", "avx512f"}, "x86_64")
    assert avx512["OPENBLAS_CORETYPE"] == numerics.OPENBLAS_CORE
    assert avx512["NPY_DISABLE_CPU_FEATURES"] == numerics.AVX512_TARGETS
    assert "NPY_DISABLE_CPU_FEATURES" not in numerics.settings({"avx2", "fma"}, "x86_64")
    assert set(numerics.settings(set(), "aarch64")) == set(numerics.THREAD_VARIABLES)

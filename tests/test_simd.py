"""The CPU-kernel pin (tactiskill.simd): which processors it pins, what it leaves to the user, that a
process importing tactiskill first runs the pinned kernels, and that the kernels are part of a
retargeting cache key."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from tactiskill import simd


def _cpuinfo(tmp_path, flags: str):
    path = tmp_path / "cpuinfo"
    path.write_text(f"processor\t: 0\nmodel name\t: Test CPU\nflags\t\t: {flags}\n\nprocessor\t: 1\nflags\t\t: {flags}\n")
    return path


def test_only_an_x86_processor_with_avx2_and_fma_is_pinned(tmp_path, monkeypatch):
    monkeypatch.setattr(simd.platform, "machine", lambda: "x86_64")
    assert simd.has_avx2(_cpuinfo(tmp_path, "fpu sse2 avx fma avx2 avx512f"))
    assert not simd.has_avx2(_cpuinfo(tmp_path, "fpu sse2 avx avx2"))  # no FMA: torch's AVX2 kernels need it
    assert not simd.has_avx2(_cpuinfo(tmp_path, "fpu sse2 avx fma"))
    assert not simd.has_avx2(tmp_path / "absent")
    monkeypatch.setattr(simd.platform, "machine", lambda: "aarch64")
    assert not simd.has_avx2(_cpuinfo(tmp_path, "fpu sse2 avx fma avx2"))


def test_pin_sets_what_is_unset_and_keeps_what_the_user_or_a_loaded_library_has(monkeypatch):
    monkeypatch.setattr(simd, "has_avx2", lambda: True)
    env = {}
    assert simd.pin(env, loaded={}) == env == {simd.TORCH_VAR: "avx2", simd.NUMPY_VAR: simd.NUMPY_VALUE}
    env = {simd.TORCH_VAR: "avx512", simd.NUMPY_VAR: ""}  # the native kernels, asked for
    assert simd.pin(env, loaded={}) == {} and env == {simd.TORCH_VAR: "avx512", simd.NUMPY_VAR: ""}
    env = {}  # numpy already loaded: its variable would come too late, and is not set
    assert simd.pin(env, loaded={"numpy": object()}) == {simd.TORCH_VAR: "avx2"} and simd.NUMPY_VAR not in env
    monkeypatch.setattr(simd, "has_avx2", lambda: False)
    env = {}
    assert simd.pin(env, loaded={}) == {} and env == {}


PROBE = ("import tactiskill, json, torch; from tactiskill.provenance import cpu; "
         "print(json.dumps(cpu()))")


def _probe(**env) -> dict:
    base = {k: v for k, v in os.environ.items() if k not in (simd.TORCH_VAR, simd.NUMPY_VAR)}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**base, **env}, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not simd.has_avx2(), reason="the pin applies to x86-64 processors with AVX2 and FMA")
def test_a_process_importing_tactiskill_runs_the_avx2_kernels_and_records_them():
    rec = _probe()
    assert rec["torch"] == "AVX2"
    assert rec["pin"] == {simd.TORCH_VAR: "avx2", simd.NUMPY_VAR: simd.NUMPY_VALUE}
    assert rec["numpy"] and not {"X86_V4", "AVX512_ICL", "AVX512_SPR"} & set(rec["numpy"])
    user = _probe(**{simd.TORCH_VAR: "default", simd.NUMPY_VAR: ""})  # the user's values win
    assert user["torch"] == "DEFAULT" and user["pin"] == {simd.TORCH_VAR: "default", simd.NUMPY_VAR: ""}


def test_the_kernels_are_part_of_the_retargeting_cache_key(synth_root, monkeypatch):
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import cache as K
    from tactiskill.retarget.retarget import RetargetConfig

    ds = TactiDexDataset(synth_root)
    sid = ds.ids[0]
    cfg = RetargetConfig()
    here = K.cache_key(ds, sid, cfg)
    assert re.fullmatch(r"torch:[A-Z0-9_]+;numpy:[A-Za-z0-9_,]+", simd.kernels())
    monkeypatch.setattr(K, "kernels", lambda: "torch:AVX512;numpy:X86_V3,X86_V4")
    assert K.cache_key(ds, sid, cfg) != here
    monkeypatch.undo()
    assert K.cache_key(ds, sid, cfg) == here

"""The compiled kernels are cached on disk (cache=True) and loaded, not recompiled, by the next
process. Checked with Numba's own compile statistics, not with timings."""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = """
import json, teleopsim as ts
from teleopsim.sim import _kernel
ts.simulate(ts.load_scenario("paper-anftsmc-v1", simulation__t_end=0.01))
st = _kernel.run_kernel.stats
print(json.dumps({"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values())}))
"""


def _probe(cache_dir: str) -> dict[str, int]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run(
        [sys.executable, "-c", PROBE],
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_second_process_loads_the_cache(tmp_path):
    first = _probe(str(tmp_path))
    second = _probe(str(tmp_path))
    assert first == {"hits": 0, "misses": 1}  # compiled and written
    assert second == {"hits": 1, "misses": 0}  # loaded from disk, nothing compiled


def test_cache_dir_is_keyed_on_every_kernel_source(tmp_path):
    # a stale cached caller (batch loop) over a changed callee (single-run loop) is what this
    # prevents: the directory name hashes all kernel files, so any change gives a fresh cache
    code = (
        "import numba, teleopsim, teleopsim._cache as c; "
        "print(numba.config.CACHE_DIR); print(c.kernel_fingerprint())"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
    ).stdout.split()
    assert out[0] == str(tmp_path / "teleopsim" / "numba" / out[1])
    from teleopsim import _cache

    files = [_cache.Path(_cache.__file__).parent / f for f in _cache._KERNEL_FILES]
    assert all(f.is_file() for f in files)

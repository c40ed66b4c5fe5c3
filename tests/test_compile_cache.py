"""The command line's persistent compilation cache (``fpvjax/_compile_cache.py``), in fresh processes."""

import json
import os
import subprocess
import sys

SCRIPT = """
import json, time, jax, jax.numpy as jnp
from fpvjax._compile_cache import enable_compilation_cache
where = enable_compilation_cache()
f = jax.jit(lambda x: jnp.cumsum(jnp.sin(x) * jnp.arange(64.0)) @ jnp.cos(x))
t = time.perf_counter()
f(jnp.ones(64)).block_until_ready()
print(json.dumps({"dir": None if where is None else str(where), "seconds": time.perf_counter() - t}))
"""


def _run(env_extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "FPVJAX_COMPILATION"))}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_cli_cache_keeps_compiled_programs_for_the_next_process(tmp_path):
    first = _run({"FPVJAX_CACHE": str(tmp_path)})
    assert first["dir"] == str(tmp_path / "jax")
    kept = sorted(p for p in (tmp_path / "jax").rglob("*") if p.is_file())
    assert kept  # the compiled program was written
    second = _run({"FPVJAX_CACHE": str(tmp_path)})
    assert second["dir"] == first["dir"]
    assert sorted(p for p in (tmp_path / "jax").rglob("*") if p.is_file()) == kept  # read back, nothing new written


def test_the_cli_cache_respects_the_users_setting_and_can_be_switched_off(tmp_path):
    own = tmp_path / "own"
    assert _run({"FPVJAX_CACHE": str(tmp_path), "JAX_COMPILATION_CACHE_DIR": str(own)})["dir"] == str(own)
    assert not (tmp_path / "jax").exists()
    assert _run({"FPVJAX_CACHE": str(tmp_path), "FPVJAX_COMPILATION_CACHE": "0"})["dir"] is None
    assert not (tmp_path / "jax").exists()

"""The whole session compiles through JAX's persistent compilation cache, as the commands do.

``uavland.cli.main.main`` turns the cache on (``enable_compilation_cache``: $UAVLAND_JAX_CACHE,
else ~/.cache/uavland/jax; "off" disables it), and JAX's config is process-wide: before this file,
every test after the first one that called ``main`` used it and the tests before it did not, so a
test's time depended on the order the suite ran in. Turned on here, at the start, every program
that takes a second or more to compile is compiled once per machine (once per session where the
cache starts empty, e.g. a fresh CI runner: point $UAVLAND_JAX_CACHE at a folder the CI keeps).
The cache holds XLA's executables keyed on the program and its flags: what runs is what the
compiler would have produced again, so no result changes.
"""

from __future__ import annotations

from uavland.cli.main import enable_compilation_cache

enable_compilation_cache()

"""The emulator: physics, devices, server. Importing it first brings numba's on-disk cache in
step with the sources (see jit_cache)."""

from instrument import jit_cache

jit_cache.refresh()

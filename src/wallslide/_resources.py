"""Up-front resource checks: refuse, from an estimate made in a moment, work that would not fit.

The estimates (:func:`wallslide.montecarlo.estimate_memory`, :func:`wallslide.reproduce.estimate_memory`)
count what the study keeps in memory at its peak, from the numbers of runs and output samples.
The limit is half of the machine's physical memory (os.sysconf), or 8 GiB where that is unknown.
"""

from __future__ import annotations

import os

from .config import ConfigError

MEMORY_FRACTION = 0.5
FALLBACK_LIMIT = 8 * 2**30


def physical_memory() -> int | None:
    """Bytes of physical memory, or None if the system does not say."""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return pages * size if pages > 0 and size > 0 else None


def memory_limit() -> tuple[int, str]:
    """(bytes, how the limit was chosen)."""
    total = physical_memory()
    if total is None:
        return FALLBACK_LIMIT, "a fixed limit (this system does not report its memory)"
    return int(MEMORY_FRACTION * total), f"half of this machine's {format_bytes(total)}"


def format_bytes(n: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"


def check_memory(what: str, estimate: float) -> None:
    """Refuse ``what`` (e.g. ``"--runs = 10000000"``) if ``estimate`` bytes exceed the limit."""
    limit, why = memory_limit()
    if estimate > limit:
        raise ConfigError(f"{what}: would need about {format_bytes(estimate)} of memory; the limit is "
                          f"{format_bytes(limit)} ({why})")

"""What the benchmarks share: the machine's description and the JSON file they write."""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path


def machine(**extra) -> dict:
    """Python, numpy, platform, CPU count, load average and BLAS threads of this run, and ``extra``
    (numpy is imported here, not at the top: a script may set its BLAS variables after importing us)."""
    import numpy as np

    return {"python": sys.version.split()[0], "numpy": np.__version__, "platform": platform.platform(),
            "cpus": os.cpu_count(), "load_avg": os.getloadavg(),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"), **extra}


def write_json(path, data: dict) -> None:
    """Write ``data`` (with ``"machine"`` added when absent) as indented JSON; say where on stderr."""
    data.setdefault("machine", machine())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}", file=sys.stderr)


def peak_rss_bytes() -> int:
    """Peak resident bytes of this process's own memory map: VmHWM of /proc/self/status. Not
    ``ru_maxrss``: on Linux it survives fork and exec, so a child of a large process (pytest, a
    benchmark driver) reports its parent's peak (825 MB under CI's pytest); ``ru_maxrss`` is only
    the fallback where /proc is missing."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

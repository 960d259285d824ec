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

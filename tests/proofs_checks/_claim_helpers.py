"""Helpers of the claim-check tests (Section 6 and appendix): CLI runner and tables to inject."""

import json

import numpy as np

from apverify.cli import main


def run_cli(capsys, *args):
    """Run ``apverify ARGS --json``; return (exit code, parsed JSON result)."""
    capsys.readouterr()
    code = main([*args, "--json"])
    out = capsys.readouterr().out
    return code, (json.loads(out) if out.strip() else None)


def bad_greedy_table(n: int = 3) -> np.ndarray:
    """A monotone, non-negative, NOT submodular table on n >= 3 elements where greedy with K = 2
    gets 0.1 and the optimum {1, 2} gets 0.9: f(S) = 0.1·[0 ∈ S] + 0.9·[{1, 2} ⊆ S]."""
    masks = np.arange(1 << n)
    return 0.1 * (masks & 1 > 0) + 0.9 * ((masks & 6) == 6)


def replace_rows(table):
    """An ``inject`` hook replacing every Q row by ``table`` (NaN entries of the original kept)."""
    def inject(name, t, policy, Q):
        out = np.array(Q, dtype=float, copy=True)
        if out.ndim == 2:
            out[:] = np.where(np.isnan(out), np.nan, table[None, :])
        return out
    return inject

"""apverify: active-perception POMDPs under test.

The vocabulary of the toolkit — models, beliefs, rewards, formats, generators, the registry and
the command — built from Satsangi, Whiteson, Oliehoek & Spaan, "Exploiting Submodular Value
Functions for Scaling Up Active Perception". Solvers live in the ``solvers`` package and claim
checks in ``proofs_checks``; both are found through entry points (:mod:`apverify.registry`).
"""

__version__ = "0.1.0"

from apverify.model import ActivePerceptionPOMDP, ModelError, POMDP  # noqa: E402
from apverify.io import load_model, save_model  # noqa: E402

__all__ = ["POMDP", "ActivePerceptionPOMDP", "ModelError", "load_model", "save_model", "__version__"]

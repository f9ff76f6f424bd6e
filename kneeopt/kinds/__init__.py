"""Problem kinds: each kind of problem file in its own module or folder.

A problem file is TOML with a top-level ``kind``. :func:`kneeopt.solve` (which ``kneeopt solve``
calls) reads it, looks the kind up in :mod:`.registry`, lets the kind load its spec and run, and
writes the kind's files and figures as one transaction.

- :mod:`.registry`: :class:`~.registry.Table` (validated TOML reading), :class:`~.registry.ProblemKind`,
  :class:`~.registry.RunReport`, the registry of kinds.
- :mod:`.estimation`: a mechanism's parameters fitted to a reference motion (seed 000).
- :mod:`.knee4dof`: the 4-DoF knee of seed 001 (model, DH, placement, pose methods, NLPs).

The NLP layer (:mod:`kneeopt.nlp`) knows no kind and no particular knee; kinds build on it.
"""

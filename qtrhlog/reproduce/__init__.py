"""``qtrhlog reproduce``: every numeric claim of the thesis recomputed by qtrhlog's own models.

A composition package (like :mod:`qtrhlog.pipeline`): it is allowed to wire stages together --
:mod:`qtrhlog.control` (chapter 5 analysis), :mod:`qtrhlog.sim` (chapter 6 simulations and
simulated logs), :mod:`qtrhlog.estimate` / :mod:`qtrhlog.evaluate` (section 4.2),
:mod:`qtrhlog.models.absorber` (section 2.5). The stages themselves never import it.

Public API (in :mod:`.run`)::

    compute_all(*, seed=0, only=None, progress=None) -> Reproduction
    write_reproduction(rep, out_dir, *, command_line=None, figures=True) -> Path

Modules: :mod:`.claims` (the claim record and one function per claim), :mod:`.ch5` (figure data of
chapters 3 and 5), :mod:`.ch6` (the chapter 6 runs), :mod:`.run` (everything together).
"""

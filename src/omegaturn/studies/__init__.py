"""The paper's experiments as data-producing functions (no plotting, no printing).

* :mod:`.paper` — the paper's reported numbers (``paper_results.json``);
* :mod:`.results` — the small frozen results every study returns (``StudyResult``, ``PaperRow``,
  ``Claim``, each with ``to_dict()``), and the paper-row and claim helpers;
* :mod:`.tasks` — one optimized turning gait per condition, run in parallel through the package's
  one job runner and cache (:mod:`omegaturn._jobs`);
* :mod:`.hard_ground` — amplitude modulation, spatial frequency and joint number (Results A-C);
* :mod:`.granular` — the granular-media study (Results D);
* :mod:`.compliance`, :mod:`.mujoco_agreement`, :mod:`.forward_agreement` — physics-engine studies
  (need ``omegaturn[sim]``; the last: forward serpenoids, MuJoCo vs quasi-static);
* :mod:`.reproduce` — everything together, rows keyed by the paper's ids (``ReproduceResult``).
"""

"""Nested evaluation of the failure predictors (issue 15, items 1, 4, 5).

* :mod:`.folds` — outer and inner folds (by flight, never by row).
* :mod:`.families` — the cheap numpy model families (ridge, the monotone elapsed-time prior).
* :mod:`.candidates` — the declared candidate set and :func:`.candidates.fit_predict`.
* :mod:`.gating` — the detector-gated variant (time to failure 0 from the first alarm on).
* :mod:`.select` — inner selection and the nested loop (pure: flights in, predictions out).
* :mod:`.report` — results.json blocks from a nested run.
* :mod:`.wcfl_nested` — NCFL / WCFL variants on the same outer folds.
* :mod:`.frozen` — the shipped configuration trained on a folder, scored on another.
"""

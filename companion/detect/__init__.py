"""Online fault detection (sans-IO): per-flight self-normalising residual CUSUM.

:mod:`companion.detect.core` holds the detector (:class:`OnlineDetector`, :class:`Detection`,
:class:`DetectorConfig`); :mod:`companion.detect.offline` chooses its settings on training
flights (``fit_detector``; ``family="logit"``/``"boost"``: the supervised cross-flight models of
:mod:`companion.detect.supervised` over :mod:`companion.detect.features`) and runs it over a
recorded flight (``alarm_time_s``);
:mod:`companion.detect.metrics` scores alarms against onsets. See docs/detection.md.
"""

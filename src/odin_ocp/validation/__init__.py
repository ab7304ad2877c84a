"""From a pool run back to the model, in the four steps a run goes through.

``runs`` (the run file, its checks, sensors, synthetic runs, feedback loops) <- ``comparison``
(simulating a run, metrics, signatures) <- ``fitting`` (parameters, least squares, residuals,
screening, the effect fitter) <- ``diagnosis`` (significance, evidence of adequacy, verdict,
``diagnose``). Imports go only that way (``tests/test_layers.py``).
"""

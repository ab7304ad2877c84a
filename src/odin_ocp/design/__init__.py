"""From a target motion to a schedule.

The problem file and its checks (``problem``), the accepted miss (``acceptance``) and the
compiled NLP blocks (``blocks``) underlie two stages: the direct transcription
(``direct/``) and the switching-time schedule built from its optimum (``switching/``).
``pipeline`` runs both for one problem, ``legs`` for a sequence of legs, and ``export``
turns a schedule into what the vehicle is sent.
"""

"""Classical visual servoing controllers (installed as ``smm_gym.controllers``): the registry,
its names and plug-ins, and ``DirectServo``, which composes a feature (``features/``), a law
(``laws/``), a depth (``depth/``) and robustness (``robustness/``); ``geometric/`` holds the
controllers that servo on geometry."""

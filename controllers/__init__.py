"""Classical visual servoing controllers (installed as ``smm_gym.controllers``)."""

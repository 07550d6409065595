"""An example smm-gym plug-in: ``servo`` (a controller), ``envs`` (an env id), ``starts.toml``."""

from pathlib import Path

#: The package's scenario file: ``smm-gym run --scenario`` accepts its path.
STARTS = Path(__file__).with_name("starts.toml")

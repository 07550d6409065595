"""The plug-in's controller: photometric servoing with a plain Gauss-Newton law."""

from smm_gym.controllers.direct_servo import DirectServo
from smm_gym.controllers.features.photometric import PhotometricFeature
from smm_gym.controllers.laws.control_laws import make_law


def example_servo(gain: float = 10.0) -> DirectServo:
    """Grey levels, Gauss-Newton at ``gain`` (1/s), L at the desired image."""
    return DirectServo("example-servo", PhotometricFeature(), make_law("gn", gain))


def not_a_policy() -> int:
    """A factory that returns no Policy (for the error tests)."""
    return 42

"""The juggler rig of the "Automated Juggler" report (seed 000): a pan/tilt arm that throws a
ball from a cradle and catches it.

- `parameters`: the report's numbers (Tables 1-3, Appendices D-F) and the two axis models.
- `geometry`: the rig frame W, where the cradle is for a pan/tilt pose and the inverse.
- `ball`: ball flight (gravity, optional drag) and its prediction.
- `cradle`: the contact condition and the catch detection.
- `rig`: both axes and the ball stepped together at a fixed dt.
"""

from cellctl.dynamics.juggler.parameters import RigParameters, pan_model, tilt_model

__all__ = ["RigParameters", "pan_model", "tilt_model"]

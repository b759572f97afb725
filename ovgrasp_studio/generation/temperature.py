"""The DDPM sampler's temperature: its default and its check, in one torch-free place.

``temperature`` scales the noise the ancestral sampler injects (1 = the exact reverse
process). 0.5 was measured, not guessed (schedulers.py: the most precise setting that keeps
the coverage of 1 on held-out objects). PipelineParams, the bench and the sampler all read
the default from here, so it is written once.
"""

from __future__ import annotations

from ovgrasp_studio.errors import InvalidInputError

DEFAULT_TEMPERATURE = 0.5
MAX_TEMPERATURE = 2.0


def check_temperature(value) -> float:
    try:
        ok = not isinstance(value, bool) and 0.0 <= float(value) <= MAX_TEMPERATURE
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InvalidInputError(f"temperature = {value!r} is not a number in 0..{MAX_TEMPERATURE:g}",
                                f"1 samples the exact reverse process, {DEFAULT_TEMPERATURE} is the default")
    return float(value)

"""Trial parameters: one frozen record, so a cached outcome knows exactly what produced it.

Calibration notes (why these numbers) live in docs/simulation.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from ovgrasp_studio.errors import InvalidInputError

# The trial protocol this version runs by default (docs/simulation.md, "Protocols"):
#   1  the object floats with gravity off and no table while the fingers close, the hand is
#      teleported to the grasp, drift is judged at the centre of mass only, 0.1 s hold
#   2  the object rests on the table under gravity from the start, the open hand comes in
#      along its approach axis from approach_distance back (touching anything on the way:
#      approach_collision), an object the closing fingers tip over is knocked_over,
#      the object must also not turn more than max_rotation_deg in the hand, 0.5 s hold
TRIAL_PROTOCOL = 2
PROTOCOLS = (1, 2)
# what protocol 1 used where protocol 2 changed a default (records without "protocol" are v1)
PROTOCOL_1_DEFAULTS = {"protocol": 1, "hold_time": 0.1}


@dataclass(frozen=True)
class TrialParams:
    protocol: int = TRIAL_PROTOCOL       # which trial runs (PROTOCOLS); TrialParams.v1() for protocol 1
    # integration
    timestep: float = 0.002              # s; contact solref below must stay >= 2 timesteps
    # the hand
    open_width: float = 0.08             # m between the pads at the start
    grip_force: float = 70.0             # N, the position servo's force limit (Franka hand: 70 N continuous)
    servo_kp: float = 10000.0            # N/m on the opening: 70 N once the pads lag the target by 7 mm
    servo_kv: float = 50.0               # N s/m, about critical for the fingers' reflected mass
    finger_armature: float = 0.1         # kg; 0.01 chatters (facts.md)
    finger_damping: float = 2.0          # N s/m per finger joint
    # contact
    torsional_friction: float = 0.005    # m: spin resistance per unit normal force (decides handle grasps)
    rolling_friction: float = 1e-4       # m
    contact_solref: tuple[float, float] = (0.004, 1.0)
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    start_penetration_tol: float = 0.001  # m: deeper hand/object overlap at the start rejects the grasp
    # the protocol: [v2: approach ->] close (v1: gravity off) -> gravity on -> lift -> shake
    approach_distance: float = 0.10      # m (v2): the open hand starts this far back along its approach axis
    approach_step: float = 0.002         # m (v2): spacing of the swept poses checked on the way in
    close_time: float = 0.3              # s, of which the servo target sweeps to 0 in close_ramp_time
    close_ramp_time: float = 0.2         # s: 0.4 m/s opening speed, so the pads do not bat the object away
    settle_time: float = 0.1             # s with gravity on before lifting
    lift_height: float = 0.10            # m, world +z
    lift_time: float = 0.4               # s
    shake_time: float = 0.6              # s
    shake_freq: float = 2.5              # Hz
    shake_amplitude: float = 0.02        # m, translation along world x and y
    shake_angle: float = 0.3             # rad, wobble about the hand's y (grasp) and x axes
    hold_time: float = 0.5               # s of stillness after the shake before judging (v1: 0.1)
    gravity: float = 9.81                # m/s^2
    # judging
    max_drift: float = 0.02              # m: object centre-of-mass motion in the hand frame
    max_rotation_deg: float = 10.0       # deg (v2): object rotation in the hand frame; also the tilt
                                         # allowed while the fingers close (more: knocked_over)
    # execution noise for robustness studies (v2; off by default): the executed grasp is the
    # commanded one moved by up to +-noise_m along each hand axis and turned by up to
    # +-noise_deg about a random axis, drawn from the trial's seed
    noise_m: float = 0.0                 # m, e.g. 0.005
    noise_deg: float = 0.0               # deg, e.g. 5
    rollout_hz: float = 30.0             # Hz of recorded rollouts

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if any(not (isinstance(v, (int, float)) and v == v and abs(v) != float("inf")) for v in values):
                raise InvalidInputError(f"TrialParams.{f.name} must be a finite number, got {value!r}")
        if self.protocol not in PROTOCOLS:
            raise InvalidInputError(f"unknown trial protocol {self.protocol!r}", hint=f"one of {PROTOCOLS}")
        positive = ("timestep", "grip_force", "servo_kp", "finger_armature", "close_time", "close_ramp_time", "lift_time", "max_drift",
                    "rollout_hz", "approach_step", "max_rotation_deg")
        for name in ("approach_distance", "noise_m", "noise_deg", "hold_time", "settle_time", "shake_time"):
            if getattr(self, name) < 0:
                raise InvalidInputError(f"TrialParams.{name} must not be negative, got {getattr(self, name)}")
        if self.protocol == 1 and (self.noise_m or self.noise_deg):
            raise InvalidInputError("execution noise needs trial protocol 2", hint="drop noise_m/noise_deg or use protocol 2")
        for name in positive:
            if getattr(self, name) <= 0:
                raise InvalidInputError(f"TrialParams.{name} must be positive, got {getattr(self, name)}")
        if not (0 < self.open_width <= 0.08):
            raise InvalidInputError(
                f"TrialParams.open_width must be in (0, 0.08] m, got {self.open_width}",
                hint="the Panda hand opens at most 0.08 m",
            )
        if self.contact_solref[0] < 2 * self.timestep:
            raise InvalidInputError(
                f"contact time constant {self.contact_solref[0]} s is below 2 timesteps ({2 * self.timestep} s)",
                hint="raise contact_solref[0] or lower timestep, or MuJoCo silently stiffens the contacts",
            )
        if self.close_ramp_time > self.close_time:
            raise InvalidInputError("TrialParams.close_ramp_time must not exceed close_time")
        if len(self.contact_solimp) != 5:
            raise InvalidInputError("TrialParams.contact_solimp takes 5 values (dmin, dmax, width, midpoint, power)")

    @classmethod
    def v1(cls, **changes) -> "TrialParams":
        """Protocol 1 (the trial before issue 16) with its own defaults, for comparisons."""
        return cls(**{**PROTOCOL_1_DEFAULTS, **changes})

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> "TrialParams":
        """Read a record; one without "protocol" was written by protocol 1 and reads as such."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise InvalidInputError(f"unknown trial parameters: {sorted(unknown)}", hint=f"known ones: {sorted(known)}")
        if data and "protocol" not in data:
            data = {**PROTOCOL_1_DEFAULTS, **data}
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

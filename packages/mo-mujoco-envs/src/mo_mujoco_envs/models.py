"""The PGMORL model variants, built from gymnasium's shipped MuJoCo assets.

PGMORL (Xu et al., ICML 2020, repository ``mit-gfx/PGMORL``, ``environments/assets``) ships
its own XML files, three of which current MuJoCo rejects (``coordinate="global"`` in hopper
and walker2d, ``collision="predefined"`` in swimmer). Rather than ship converted copies, each
function below loads gymnasium's stock asset (already converted to local coordinates) into a
:class:`mujoco.MjSpec` and applies exactly the changes that separate PGMORL's file from the
stock one, so that every change is visible here. Each change was checked against the reference
XML; ``tests/envs/test_models.py`` checks the compiled results.

=============  ==================================================================================
robot          changes relative to gymnasium's asset
=============  ==================================================================================
half_cheetah   floor 80 x 80 (stock 40 x 40)
hopper         default joint damping 40 (stock 1); hinge joint limits removed (stock ranges
               -150..0, -150..0, -45..45 degrees); ctrlrange +-2, +-2, +-4 with gears 200, 200,
               300 (stock +-1 and 200 each); foot body origin at the foot's centre; floor 80 x 80
swimmer        gear 300 (stock 150)
walker2d       default joint damping 3 (stock 0.1); geom density 1500 (stock 1000); both foot
               body origins at the feet's centres; floor texture repeat 30 (stock 60)
ant            gear 100 (stock 150); floor 300 x 300 (stock 40 x 40), texture repeat 75
humanoid       floor 100 x 100 (stock 20 x 20), texture repeat 180; plus a sensor (see below)
=============  ==================================================================================

Two changes are not PGMORL's own:

* ``half_cheetah``: the stock ``settotalmass="14"`` is deprecated in MuJoCo 4 (compiling it warns
  and writes ``MUJOCO_LOG.TXT``), so it is applied after compiling with ``mj_setTotalmass`` and
  ``mj_setConst``, which gives a bit-identical model (:func:`compile_model`).
* ``humanoid``: a ``framelinacc`` sensor on the torso. It has no effect on the dynamics; it makes
  every ``mj_forward`` call ``mj_rnePostConstraint``, so that ``data.cfrc_ext`` (part of the
  observation) holds the contact forces in the single env and in the batched one alike.

The foot change in hopper and walker2d moves only the body's frame: PGMORL wrote the foot's
origin as the centre of its capsule, while gymnasium's conversion of gym's file put it at the
capsule's front end on the ground. Geoms and joints stay where they are in the world, so the
dynamics are unchanged and only ``data.xpos`` of the foot differs.

Swimmer keeps gymnasium's joint names (``free_body_rot``, ``motor1_rot``, ``motor2_rot``;
PGMORL: ``rot``, ``rot2``, ``rot3``), and gymnasium's ``contype="0"`` geoms reproduce
``collision="predefined"`` with no contact pairs: nothing collides.

Examples
--------
>>> from mo_mujoco_envs import models
>>> model = models.compile_model(models.hopper_spec())
>>> model.actuator_gear[:, 0].tolist(), model.actuator_ctrlrange.tolist()
([200.0, 200.0, 300.0], [[-2.0, 2.0], [-2.0, 2.0], [-4.0, 4.0]])
>>> bool(model.jnt_limited.any())
False
"""

from __future__ import annotations

import importlib.resources

import mujoco
import numpy as np

__all__ = [
    "ant_spec",
    "compile_model",
    "half_cheetah_spec",
    "hopper_spec",
    "humanoid_spec",
    "swimmer_spec",
    "walker2d_spec",
]


def _stock_spec(filename: str) -> mujoco.MjSpec:
    """Gymnasium's shipped asset ``filename`` as an editable spec."""
    # The folder is found from the parent package: importing gymnasium.envs.mujoco itself
    # would import gymnasium's renderer (glfw, OpenGL), which building a model never needs.
    path = importlib.resources.files("gymnasium.envs") / "mujoco" / "assets" / filename
    return mujoco.MjSpec.from_file(str(path))


def _set_floor(spec: mujoco.MjSpec, size: tuple[float, float, float]) -> None:
    spec.geom("floor").size = size


def _set_texrepeat(spec: mujoco.MjSpec, repeat: float) -> None:
    spec.material("MatPlane").texrepeat = [repeat, repeat]


def _set_gears(spec: mujoco.MjSpec, gears: list[float]) -> None:
    assert len(gears) == len(spec.actuators)
    for actuator, gear in zip(spec.actuators, gears, strict=True):
        actuator.gear[0] = gear


def _set_damping(spec: mujoco.MjSpec, joints: list[str], damping: float) -> None:
    # Only the joints that inherit the default class: the root joints set damping="0" explicitly.
    for name in joints:
        spec.joint(name).damping[0] = damping  # the linear coefficient


def _move_body_origin(body: mujoco.MjsBody, pos: list[float]) -> None:
    """Move ``body``'s frame to ``pos`` (in its parent's frame), keeping its children in place."""
    assert np.array_equal(body.quat, [1.0, 0.0, 0.0, 0.0])
    shift = np.asarray(pos, dtype=np.float64) - body.pos
    body.pos = pos
    for child in [*body.joints, *body.geoms, *body.sites, *body.cameras, *body.bodies]:
        child.pos = child.pos - shift
    for geom in body.geoms:
        assert np.isnan(geom.fromto[0])  # stock hopper / walker2d geoms use pos + quat


def half_cheetah_spec() -> mujoco.MjSpec:
    """PGMORL's half_cheetah: the stock model with an 80 x 80 floor."""
    spec = _stock_spec("half_cheetah.xml")
    _set_floor(spec, (80.0, 80.0, 80.0))
    return spec


def hopper_spec() -> mujoco.MjSpec:
    """PGMORL's hopper: damped, unlimited joints and stronger, wider-ranged motors.

    Examples
    --------
    >>> spec = hopper_spec()
    >>> spec.joint("thigh_joint").damping[0], spec.joint("thigh_joint").limited.name
    (np.float64(40.0), 'mjLIMITED_FALSE')
    """
    spec = _stock_spec("hopper.xml")
    hinges = ["thigh_joint", "leg_joint", "foot_joint"]
    _set_damping(spec, hinges, 40.0)
    for name in hinges:
        joint = spec.joint(name)
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.range = [0.0, 0.0]
    _set_gears(spec, [200.0, 200.0, 300.0])
    for actuator, bound in zip(spec.actuators, [2.0, 2.0, 4.0], strict=True):
        actuator.ctrlrange = [-bound, bound]
    # PGMORL: foot body at (0.065, 0, 0.1) in the world; the leg body sits at z = 0.35.
    _move_body_origin(spec.body("foot"), [0.065, 0.0, -0.25])
    _set_floor(spec, (80.0, 80.0, 80.0))
    return spec


def swimmer_spec() -> mujoco.MjSpec:
    """PGMORL's swimmer: motor gears 300."""
    spec = _stock_spec("swimmer.xml")
    _set_gears(spec, [300.0, 300.0])
    return spec


def walker2d_spec() -> mujoco.MjSpec:
    """PGMORL's walker2d: heavier (density 1500) and more damped (damping 3) legs."""
    spec = _stock_spec("walker2d.xml")
    legs = [f"{part}{side}_joint" for side in ("", "_left") for part in ("thigh", "leg", "foot")]
    _set_damping(spec, legs, 3.0)
    for geom in spec.geoms:
        geom.density = 1500.0
    # PGMORL: foot bodies at (0.1, 0, 0.1) in the world; the leg bodies sit at z = 0.35.
    for foot in ("foot", "foot_left"):
        _move_body_origin(spec.body(foot), [0.1, 0.0, -0.25])
    _set_texrepeat(spec, 30.0)
    return spec


def ant_spec() -> mujoco.MjSpec:
    """PGMORL's ant: motor gears 100 and a 300 x 300 floor."""
    spec = _stock_spec("ant.xml")
    _set_gears(spec, [100.0] * 8)
    _set_floor(spec, (300.0, 300.0, 300.0))
    _set_texrepeat(spec, 75.0)
    return spec


def humanoid_spec() -> mujoco.MjSpec:
    """PGMORL's humanoid: a 100 x 100 floor, plus the sensor that makes ``cfrc_ext`` computed."""
    spec = _stock_spec("humanoid.xml")
    _set_floor(spec, (100.0, 100.0, 0.125))
    _set_texrepeat(spec, 180.0)
    spec.add_sensor(
        name="torso_linacc",
        type=mujoco.mjtSensor.mjSENS_FRAMELINACC,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,
        objname="torso",
    )
    return spec


def compile_model(spec: mujoco.MjSpec, /) -> mujoco.MjModel:
    """Compile ``spec`` (left unchanged), applying a ``settotalmass`` after compiling.

    Parameters
    ----------
    spec : mujoco.MjSpec
        One of this module's specs, or any spec.

    Returns
    -------
    mujoco.MjModel
        The model. A positive ``spec.compiler.settotalmass`` is applied with ``mj_setTotalmass``
        and ``mj_setConst``, bit-identical to the deprecated compiler attribute.

    Examples
    --------
    >>> model = compile_model(half_cheetah_spec())
    >>> round(float(model.body_mass.sum()), 12)
    14.0
    """
    total_mass = spec.compiler.settotalmass
    if total_mass <= 0:
        return spec.compile()
    spec = spec.copy()
    spec.compiler.settotalmass = -1.0
    model = spec.compile()
    mujoco.mj_setTotalmass(model, total_mass)
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model

"""The PGMORL model variants, built from gymnasium's shipped MuJoCo assets.

PGMORL (Xu et al., ICML 2020, ``mit-gfx/PGMORL``, ``environments/assets``) ships XML files that
current MuJoCo partly rejects. Each ``*_spec`` function below loads gymnasium's stock asset into
a :class:`mujoco.MjSpec` and applies exactly the changes that separate PGMORL's file from it, so
every change is visible in one function per robot; :func:`compile_model` compiles a spec. The
table of changes, the two that are not PGMORL's own and why: the package README, "Models".
``tests/envs/test_models.py`` checks the compiled results against PGMORL's XML.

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

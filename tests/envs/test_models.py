"""The PGMORL model variants: each change of mo_mujoco_envs.models, against the reference XMLs.

Expected values are read off PGMORL's environments/assets/*.xml (mit-gfx/PGMORL). Hopper and
walker2d are written there in global coordinates, so their geometry is checked in the world
frame after a forward pass.
"""

from __future__ import annotations

import importlib.resources

import mujoco
import numpy as np
import pytest

from mo_mujoco_envs import models


def _stock(filename: str) -> mujoco.MjModel:
    """Gymnasium's shipped asset, loaded here rather than by the module under test."""
    path = importlib.resources.files("gymnasium.envs") / "mujoco" / "assets" / filename
    return models.compile_model(mujoco.MjSpec.from_file(str(path)))


def _forward(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def _capsule_ends(model, data, name):
    """World coordinates of a capsule's axis end points (PGMORL's ``fromto``), sorted by x, z."""
    geom = model.geom(name)
    axis = data.geom(name).xmat.reshape(3, 3)[:, 2] * geom.size[1]
    ends = np.array([data.geom(name).xpos - axis, data.geom(name).xpos + axis])
    return ends[np.lexsort((ends[:, 2], ends[:, 0]))]


def test_hopper_matches_pgmorl():
    model = models.compile_model(models.hopper_spec())
    data = _forward(model)
    hinges = ["thigh_joint", "leg_joint", "foot_joint"]
    assert [model.joint(j).dofadr[0] for j in hinges] == [3, 4, 5]
    np.testing.assert_array_equal(model.dof_damping, [0, 0, 0, 40, 40, 40])
    np.testing.assert_array_equal(model.jnt_limited, [0] * 6)
    np.testing.assert_array_equal(model.actuator_gear[:, 0], [200, 200, 300])
    np.testing.assert_array_equal(model.actuator_ctrlrange, [[-2, 2], [-2, 2], [-4, 4]])
    np.testing.assert_array_equal(model.actuator_ctrllimited, [1, 1, 1])
    np.testing.assert_array_equal(model.geom("floor").size, [80, 80, 80])
    # PGMORL: <body name="foot" pos="0.065 0 0.1">, joint at z=0.1, fromto="-0.13 0 0.1 0.26 0 0.1"
    np.testing.assert_allclose(data.body("foot").xpos, [0.065, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(data.joint("foot_joint").xanchor, [0, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(
        _capsule_ends(model, data, "foot_geom"), [[-0.13, 0, 0.1], [0.26, 0, 0.1]], atol=1e-12
    )
    np.testing.assert_allclose(
        _capsule_ends(model, data, "leg_geom"), [[0, 0, 0.1], [0, 0, 0.6]], atol=1e-12
    )
    np.testing.assert_allclose(data.joint("leg_joint").xanchor, [0, 0, 0.6], atol=1e-12)
    np.testing.assert_allclose(data.joint("thigh_joint").xanchor, [0, 0, 1.05], atol=1e-12)
    assert model.qpos0[1] == 1.25  # the jump objective's reference height


def test_hopper_foot_change_leaves_the_dynamics_alone():
    stock = _stock("hopper.xml")
    ours = models.compile_model(models.hopper_spec())
    np.testing.assert_allclose(ours.body_mass, stock.body_mass, rtol=1e-14)
    stock_data, ours_data = _forward(stock), _forward(ours)
    np.testing.assert_allclose(ours_data.xipos, stock_data.xipos, atol=1e-14)
    np.testing.assert_allclose(ours_data.geom_xpos, stock_data.geom_xpos, atol=1e-14)


def test_walker2d_matches_pgmorl():
    model = models.compile_model(models.walker2d_spec())
    data = _forward(model)
    np.testing.assert_array_equal(model.dof_damping, [0, 0, 0] + [3] * 6)
    np.testing.assert_array_equal(model.jnt_limited, [0, 0, 0] + [1] * 6)
    stock = _stock("walker2d.xml")
    np.testing.assert_allclose(model.body_mass, stock.body_mass * 1.5, rtol=1e-14)
    np.testing.assert_array_equal(model.actuator_gear[:, 0], [100] * 6)
    for foot in ("foot", "foot_left"):
        # PGMORL: <body pos="0.1 0 0.1">, fromto="-0.0 0 0.1 0.2 0 0.1"
        np.testing.assert_allclose(data.body(foot).xpos, [0.1, 0, 0.1], atol=1e-12)
        np.testing.assert_allclose(
            _capsule_ends(model, data, f"{foot}_geom"), [[0, 0, 0.1], [0.2, 0, 0.1]], atol=1e-12
        )
    # the two feet keep gymnasium's (and PGMORL's) frictions 0.9 and 1.9
    assert model.geom("foot_geom").friction[0] == 0.9
    assert model.geom("foot_left_geom").friction[0] == 1.9
    assert list(model.mat("MatPlane").texrepeat) == [30, 30]


@pytest.mark.parametrize(
    ("spec", "stock", "gears", "floor"),
    [
        (models.swimmer_spec, "swimmer.xml", [300.0] * 2, [40, 40, 0.1]),
        (models.ant_spec, "ant.xml", [100.0] * 8, [300, 300, 300]),
        (models.half_cheetah_spec, "half_cheetah.xml", [120, 90, 60, 120, 60, 30], [80, 80, 80]),
        (models.humanoid_spec, "humanoid.xml", None, [100, 100, 0.125]),
    ],
)
def test_other_robots_change_only_gears_and_floor(spec, stock, gears, floor):
    model, reference = models.compile_model(spec()), _stock(stock)
    if gears is not None:
        np.testing.assert_array_equal(model.actuator_gear[:, 0], gears)
    else:
        np.testing.assert_array_equal(model.actuator_gear, reference.actuator_gear)
    np.testing.assert_array_equal(model.geom("floor").size, floor)
    for field in ("body_mass", "body_inertia", "dof_damping", "jnt_range", "actuator_ctrlrange"):
        np.testing.assert_array_equal(getattr(model, field), getattr(reference, field))
    assert model.opt.timestep == reference.opt.timestep


def test_swimmer_has_no_collisions_like_collision_predefined():
    model = models.compile_model(models.swimmer_spec())
    assert not (model.geom_contype & model.geom_conaffinity).any()


def test_humanoid_sensor_computes_contact_forces_without_changing_dynamics():
    ours = models.compile_model(models.humanoid_spec())
    stock = _stock("humanoid.xml")
    assert ours.nsensor == 1
    assert stock.nsensor == 0
    data_ours, data_stock = mujoco.MjData(ours), mujoco.MjData(stock)
    for data in (data_ours, data_stock):
        data.qpos[2] = 1.0  # feet in the floor: contacts
    for model, data in ((ours, data_ours), (stock, data_stock)):
        mujoco.mj_step(model, data, nstep=3)
        mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(data_ours.qpos, data_stock.qpos)
    assert np.abs(data_ours.cfrc_ext).sum() > 0
    assert np.abs(data_stock.cfrc_ext).sum() == 0  # what mujoco-py 2.0 gave PGMORL


def test_half_cheetah_total_mass_is_bit_identical_to_the_deprecated_attribute():
    spec = models.half_cheetah_spec()
    assert spec.compiler.settotalmass == 14.0
    with pytest.warns(UserWarning, match="settotalmass"):
        reference = spec.compile()
    model = models.compile_model(spec)
    assert spec.compiler.settotalmass == 14.0  # the caller's spec is not modified
    for field in ("body_mass", "body_inertia", "body_subtreemass", "dof_invweight0"):
        np.testing.assert_array_equal(getattr(model, field), getattr(reference, field))

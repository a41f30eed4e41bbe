import mujoco
import numpy as np
import pytest

from sim.body import FINGERTIP_SITE, INDEPENDENT_JOINTS, MUSCLES, arm_spec, joint_name, landmarks


@pytest.fixture(scope="module")
def arm() -> mujoco.MjModel:
    return arm_spec().compile()


def test_exactly_the_papers_26_muscles_in_action_order(arm):
    assert arm.nu == 26
    assert [arm.actuator(i).name for i in range(arm.nu)] == list(MUSCLES)
    assert all(arm.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE for i in range(arm.nu))
    # Each muscle keeps its own tendon and nothing else remains.
    assert arm.ntendon == 26
    assert {arm.tendon(i).name for i in range(arm.ntendon)} == {f"{m}_tendon" for m in MUSCLES}


def test_five_independent_dof_plus_coupled_shoulder_girdle(arm):
    names = {arm.joint(i).name for i in range(arm.njnt)}
    for joint in INDEPENDENT_JOINTS:
        assert joint_name(joint) in names
    for removed in ("flexion_r", "deviation_r", "mcp2_flexion_r", "cmc_flexion", "pm3_flexion_r"):
        assert removed not in names
    coupled = {arm.joint(arm.eq_obj1id[e]).name for e in range(arm.neq)}
    assert names == coupled | {joint_name(j) for j in INDEPENDENT_JOINTS}
    assert arm.neq == 11 and all(arm.eq_active0)


def test_coupling_constraints_drive_the_girdle_with_shoulder_elevation(arm):
    data = mujoco.MjData(arm)
    elevation = arm.joint("shoulder_elv_r")
    data.qpos[elevation.qposadr[0]] = 1.0
    for _ in range(500):
        data.qpos[elevation.qposadr[0]] = 1.0
        data.qvel[:] = 0
        mujoco.mj_step(arm, data)
    for e in range(arm.neq):
        dependent, independent = arm.eq_obj1id[e], arm.eq_obj2id[e]
        expected = np.polynomial.polynomial.polyval(data.qpos[arm.jnt_qposadr[independent]], arm.eq_data[e, :5])
        # Soft constraints against passive muscle forces: close, not exact.
        assert data.qpos[arm.jnt_qposadr[dependent]] == pytest.approx(expected, abs=0.05)
    clavicle = arm.joint("sternoclavicular_r2_r")
    assert data.qpos[clavicle.qposadr[0]] == pytest.approx(-0.242, abs=0.05)


def test_two_ms_step_and_fingertip_at_the_index_tip(arm):
    assert arm.opt.timestep == pytest.approx(0.002)
    data = mujoco.MjData(arm)
    mujoco.mj_kinematics(arm, data)
    tip = data.site(FINGERTIP_SITE).xpos
    # The extended index finger reaches further from the wrist than the flexed middle finger.
    wrist = data.body("lunate_r").xpos
    middle = data.body("distph3_r").xpos
    assert np.linalg.norm(tip - wrist) > np.linalg.norm(middle - wrist) + 0.03
    # The arm hangs at the body's right side (-y), below the shoulder.
    shoulder = landmarks().shoulder
    assert tip[2] < shoulder[2] - 0.5 and tip[1] < 0


def test_build_is_deterministic_and_cached():
    first, second = arm_spec(), arm_spec()
    assert first is not second  # private copies, safe to attach
    a, b = first.compile(), second.compile()
    for field in ("body_pos", "body_quat", "body_mass", "tendon_lengthspring", "actuator_gainprm", "site_pos"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_only_the_fingertip_can_touch_anything(arm):
    collidable = [arm.geom(i).name for i in range(arm.ngeom) if arm.geom_contype[i] or arm.geom_conaffinity[i]]
    assert collidable == ["fingertip_pad"]

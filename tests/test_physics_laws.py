"""Physical laws the simulation core must obey."""
import mujoco
import numpy as np
import pytest

from pushstep.physics.measures import point_in_hull
from pushstep.world.layouts import line, single
from pushstep.world.push import PushSchedule
from pushstep.world.scene import SceneConfig, build_scene
from pushstep.world.sim import Simulation


def _floating_scene(layout):
    scene = build_scene(layout, config=SceneConfig())
    scene.model.opt.gravity[:] = 0.0
    return scene


def _lift(scene, height=1.5):
    qpos = scene.data.qpos[scene.index.qpos].copy()
    qpos[:, 2] += height
    return qpos


@pytest.mark.parametrize("angle", [0.0, 135.0, 260.0])
def test_impulse_equals_change_of_linear_momentum(angle):
    scene = _floating_scene(single(heading=0.4))
    sim = Simulation(scene, PushSchedule.single(angle, 150.0, 0.5, onset_s=0.1))
    sim.reset(_lift(scene))
    sim.physics_step()
    before = sim.measure().linear_momentum[0].copy()
    for _ in range(30):
        sim.control_step()
    change = sim.measure().linear_momentum[0] - before
    impulse = sim.applied_impulse[0]
    assert np.linalg.norm(impulse) == pytest.approx(75.0, rel=1e-6)
    assert np.linalg.norm(change - impulse) <= 0.01 * np.linalg.norm(impulse)
    direction = np.deg2rad(angle) + 0.4
    assert impulse[:2] / np.linalg.norm(impulse) == pytest.approx([np.cos(direction), np.sin(direction)], abs=1e-9)


def test_push_at_back_site_changes_angular_momentum_by_its_moment():
    """dL/dt about the CoM equals (r_site - CoM) x F when the push is the only external force."""
    scene = _floating_scene(single())
    sim = Simulation(scene, PushSchedule.single(0.0, 100.0, 0.2, onset_s=0.0))
    sim.reset(_lift(scene))
    sim.physics_step()
    site = scene.index.site["push_back"][0]
    expected = np.zeros(3)
    L0 = sim.measure().angular_momentum[0].copy()
    for _ in range(24):
        force = sim.pushes.active(scene.time)[0] * np.array([100.0, 0, 0])
        lever = scene.data.site_xpos[site] - scene.data.sensordata[scene.index.sensor_com[0]]
        expected += np.cross(lever, force) * scene.model.opt.timestep
        sim.physics_step()
    change = sim.measure().angular_momentum[0] - L0
    assert np.linalg.norm(change - expected) <= 0.03 * np.linalg.norm(expected)
    assert expected[1] > 0  # a push from behind above the CoM pitches the body forward (+y)


@pytest.mark.parametrize("condim", [4, 6])
def test_a_stance_on_torsional_or_rolling_friction_still_carries_its_weight(condim):
    """The contact table decodes every pyramid size: with torsional (4) or rolling (6) friction on the feet
    the standing body's contacts still carry its weight, no more, with the CoP under the CoM."""
    scene = build_scene(single())
    feet = [scene.model.geom(f"a0/{side}_foot").id for side in ("left", "right")]
    scene.model.geom_condim[feet] = condim
    sim = Simulation(scene)
    sim.reset()
    for _ in range(45):
        sim.control_step()
    m = sim.measure()
    assert {int(d) for d in scene.data.contact.dim[: scene.data.ncon]} == {condim}
    assert m.vertical_ground_force[0] == pytest.approx(scene.skeleton.mass * 9.81, rel=0.01)
    assert np.linalg.norm(m.cop[0, :2] - m.com[0, :2]) < 0.01


def test_static_stance_cop_under_com_and_inside_base_of_support():
    scene = build_scene(single())
    sim = Simulation(scene)
    sim.reset()
    for _ in range(45):
        sim.control_step()
    m = sim.measure()
    assert m.cop_valid[0]
    assert np.linalg.norm(m.cop[0, :2] - m.com[0, :2]) < 0.01
    assert m.vertical_ground_force[0] == pytest.approx(scene.skeleton.mass * 9.81, rel=0.01)
    contacts = sim.last_contacts
    feet = contacts.position[(contacts.agent.max(axis=1) == 0)][:, :2]
    assert point_in_hull(m.cop[0, :2], feet)
    assert not m.fallen[0]


def test_rigid_translation_kinetic_energy_and_momentum():
    scene = _floating_scene(single())
    sim = Simulation(scene)
    sim.reset(_lift(scene))
    velocity = np.array([0.7, -0.3, 0.2])
    scene.data.qvel[scene.index.qvel[0, :3]] = velocity
    mujoco.mj_forward(scene.model, scene.data)
    sim.physics_step()
    m = sim.measure()
    mass = scene.skeleton.mass
    assert m.kinetic_energy[0] == pytest.approx(0.5 * mass * velocity @ velocity, rel=1e-3)
    assert m.linear_momentum[0] == pytest.approx(mass * velocity, rel=1e-3)


def test_colliding_agents_conserve_momentum_and_contact_forces_match():
    """Two floating agents collide: total momentum is conserved and the change of the struck agent's
    momentum equals the time integral of the decoded contact forces on it (Newton's 3rd law)."""
    scene = _floating_scene(line(2, spacing=0.6))
    scene.config  # colours already differ for neighbours
    sim = Simulation(scene)
    sim.reset(_lift(scene))
    scene.data.qvel[scene.index.qvel[0, 0]] = 1.5
    mujoco.mj_forward(scene.model, scene.data)
    mujoco.mj_step1(scene.model, scene.data)
    sim.physics_step()
    m0 = sim.measure()
    p0 = m0.linear_momentum.copy()
    on_second = np.zeros(3)
    dt = scene.model.opt.timestep
    for _ in range(60):
        sim.physics_step()
        table = sim.last_contacts
        rows = (table.agent[:, 0] == 0) & (table.agent[:, 1] == 1)
        on_second += table.force[rows].sum(axis=0) * dt
        rows = (table.agent[:, 0] == 1) & (table.agent[:, 1] == 0)
        on_second -= table.force[rows].sum(axis=0) * dt
    p1 = sim.measure().linear_momentum
    assert np.linalg.norm(on_second) > 5.0, "the agents must have collided"
    assert np.linalg.norm(p1.sum(axis=0) - p0.sum(axis=0)) < 1e-4 * np.linalg.norm(p0.sum(axis=0))
    assert np.linalg.norm((p1[1] - p0[1]) - on_second) < 0.02 * np.linalg.norm(on_second)
    assert any(e.other_agent == 1 for e in sim.contact_log.events)


def test_a_retired_agent_falls_freely_and_leaves_the_others_alone():
    """Retired (e.g. a fallen trial agent): no contact and no push act on it, so its CoM falls at g from rest,
    z_n = z0 - g dt^2 n (n + 1) / 2 after n semi-implicit Euler steps (-> z0 - g t^2 / 2), while its neighbour
    keeps standing; a reset brings it back onto the floor."""
    scene = build_scene(line(2, spacing=3.0))
    sim = Simulation(scene, PushSchedule(angle_deg=np.zeros(2), force_N=np.array([60.0, 0.0]),
                                         onset_s=np.zeros(2), duration_s=np.array([5.0, 0.0])))
    sim.reset()
    for _ in range(10):
        sim.control_step()
    scene.retire([0])
    com = scene.index.sensor_com
    z0, t0 = scene.data.sensordata[com[0, 2]], scene.time
    standing = scene.data.sensordata[com[1]].copy()
    impulse = sim.applied_impulse[0].copy()
    for _ in range(30):
        sim.control_step()
    dt = scene.model.opt.timestep
    n = round((scene.time - t0) / dt)
    g = -scene.model.opt.gravity[2]
    assert scene.data.sensordata[com[0, 2]] == pytest.approx(z0 - g * dt ** 2 * n * (n + 1) / 2, abs=1e-3)
    assert sim.applied_impulse[0] == pytest.approx(impulse)  # the push stopped acting on it
    assert np.linalg.norm(scene.data.sensordata[com[1]] - standing) < 0.02
    assert scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    scene.reset(agents=np.array([0]))
    for _ in range(30):
        sim.control_step()
    assert not scene.retired.any()
    assert scene.data.sensordata[com[0, 2]] > 0.8  # it stands on the floor again


def _perturbed_stance(seed, config=None):
    """A single humanoid standing 0.02 rad (per joint, seeded) off the neutral pose its servos hold."""
    from pushstep.body.skeleton import skeleton

    sk = skeleton()
    scene = build_scene(single(), config=config)
    sim = Simulation(scene)
    qpos = sk.neutral_qpos.copy()[None]
    low, high = sk.joint_range.T
    qpos[:, 7:] = np.clip(qpos[:, 7:] + np.random.default_rng(seed).normal(0.0, 0.02, sk.dof), low, high)
    sim.reset(qpos)
    sim.set_targets(sk.neutral_qpos[None, 7:])
    feet = scene.index.body[0, [sk.body_index("left_foot"), sk.body_index("right_foot")]]
    for _ in range(90):  # 3 s to settle
        sim.control_step()
    return scene, sim, feet


@pytest.mark.parametrize("seed", [1, 2])
def test_a_perturbed_pd_stance_comes_to_rest_instead_of_chattering(seed):
    """Held by its servos, a stance started slightly off the servo targets settles: no limit cycle between the
    servos and the foot contacts keeps it vibrating, and so nothing walks the feet over the floor (with ankle
    armature 0.02 the ankles kept chattering at ~0.2 rad/s and the feet turned up to 22 deg in 6 s)."""
    scene, sim, feet = _perturbed_stance(seed)
    speeds, path = [], np.zeros(2)
    for _ in range(60):
        before = scene.data.xpos[feet, :2].copy()
        sim.control_step()
        speeds.append(np.abs(scene.data.qvel[scene.index.qvel[0, 6:]]).max())
        path += np.linalg.norm(scene.data.xpos[feet, :2] - before, axis=1)
    assert max(speeds) < 0.01  # rad/s (chattering: ~0.2)
    # what is left is the slow creep of soft friction under the stance's internal stress (~2 mm/s;
    # SceneConfig.noslip_iterations removes it); chattering feet travelled ~5 cm in 2 s
    assert path.max() < 0.01  # m in 2 s


@pytest.mark.parametrize("seed", [1, 2])
def test_noslip_iterations_stop_the_creep_of_soft_friction(seed):
    scene, sim, feet = _perturbed_stance(seed, SceneConfig(noslip_iterations=2))
    start = scene.data.xpos[feet, :2].copy()
    for _ in range(60):
        sim.control_step()
    assert np.linalg.norm(scene.data.xpos[feet, :2] - start, axis=1).max() < 0.0005  # m in 2 s (without: 3-4 mm)

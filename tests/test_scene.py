import numpy as np
import pytest

from pushstep.body.skeleton import skeleton
from pushstep.world.layouts import crowd, line, line_abreast, single
from pushstep.world.props import MovingWall, Props, wall_ahead
from pushstep.world.scene import SceneConfig, build_scene, colour_agents
from pushstep.world.sim import Simulation


def test_humanoid_is_an_adult_with_human_proportions():
    sk = skeleton()
    assert 70.0 <= sk.mass <= 75.0
    assert 28 <= sk.dof <= 34
    scene = build_scene(single())
    data, site = scene.data, scene.index.site
    assert 1.70 <= data.site_xpos[site["head_top"][0], 2] <= 1.80
    hands = data.site_xpos[[site["left_palm"][0], site["right_palm"][0]], 2]
    assert np.all((0.75 <= hands) & (hands <= 0.85))
    assert np.all(sk.joint_range[:, 0] < sk.joint_range[:, 1])
    assert np.all(sk.kp > 0) and np.all(sk.kd > 0)


def test_index_maps_place_agents_at_layout_positions_and_headings():
    layout = line_abreast(3, spacing=0.8, heading=0.7)
    scene = build_scene(layout)
    pelvis = scene.data.xpos[scene.index.root_body]
    assert pelvis[:, :2] == pytest.approx(layout.positions, abs=1e-9)
    sim = Simulation(scene)
    sim.reset()
    sim.physics_step()
    assert sim.measure().heading == pytest.approx(layout.headings, abs=1e-6)
    # Every agent owns the same number of geoms, bodies and actuators, none shared.
    assert len(np.unique(scene.index.geom)) == scene.index.geom.size
    assert len(np.unique(scene.index.actuator)) == 3 * skeleton().dof


def test_self_collision_off_agents_collide():
    scene = build_scene(line(2, spacing=0.5))
    model, index = scene.model, scene.index
    a, b = index.geom[0], index.geom[1]

    def collide(g1, g2):
        return bool((model.geom_contype[g1] & model.geom_conaffinity[g2]) or
                    (model.geom_contype[g2] & model.geom_conaffinity[g1]))

    assert not any(collide(g1, g2) for g1 in a for g2 in a)
    assert all(collide(g1, g2) for g1 in a for g2 in b)
    assert all(collide(g, scene.floor_geom) for g in a)


def test_colouring_separates_neighbours():
    layout = crowd(200, density=3.0, seed=0)
    colours = colour_agents(layout.positions, 2.2)
    assert colours.max() <= 30
    from scipy.spatial import cKDTree
    pairs = cKDTree(layout.positions).query_pairs(1.5, output_type="ndarray")
    assert np.all(colours[pairs[:, 0]] != colours[pairs[:, 1]])


def test_quiet_stance_under_pd_hold_does_not_fall():
    scene = build_scene(single())
    sim = Simulation(scene)
    sim.reset()
    for _ in range(150):
        sim.control_step()
    m = sim.measure()
    assert not m.fallen[0]
    assert np.linalg.norm(m.com_velocity[0]) < 0.05


def test_static_wall_stops_an_agent_and_moving_wall_moves():
    scene = build_scene(single(), Props(walls=(wall_ahead(1.0),)))
    geom = scene.model.geom("wall0").id
    face_x = scene.data.geom_xpos[geom, 0] - scene.model.geom_size[geom, 0]
    assert face_x == pytest.approx(1.0)
    wall = MovingWall(start_point=(-0.5, 0.0), normal=(1.0, 0.0), speed_times=(0.0, 1.0), speed_values=(1.0, 1.0))
    scene = build_scene(single(), Props(moving_walls=(wall,)))
    sim = Simulation(scene)
    sim.reset()
    geom = scene.model.geom("moving_wall0").id
    start = scene.data.geom_xpos[geom, 0]
    for _ in range(9):
        sim.control_step()
    assert scene.data.geom_xpos[geom, 0] - start == pytest.approx(wall.travel(scene.time), abs=1e-6)
    assert wall.travel(0.3) == pytest.approx(0.3)


def test_hand_on_shoulder_contact_is_recognised():
    """Agent 0 stands behind agent 1 with both arms raised forward onto 1's shoulders."""
    sk = skeleton()
    scene = build_scene(line(2, spacing=0.56), config=SceneConfig(record_contacts=True))
    qpos = scene.data.qpos[scene.index.qpos].copy()
    for side in ("left", "right"):
        qpos[0, 7 + sk.joint_index(f"{side}_shoulder_flex")] = np.deg2rad(80)
        qpos[0, 7 + sk.joint_index(f"{side}_elbow_flex")] = np.deg2rad(10)
        qpos[0, 7 + sk.joint_index(f"{side}_shoulder_abd")] = np.deg2rad(-4)
    sim = Simulation(scene)
    sim.reset(qpos)
    for _ in range(15):
        sim.control_step()
    events = [e for e in sim.contact_log.events if e.agent == 0 and e.other_agent == 1]
    assert events, "the hands must reach the other agent"
    hands = [e for e in events if e.body.endswith("hand")]
    assert any(e.hand_on_shoulder for e in hands)
    assert all(e.impulse_Ns >= 0 for e in events)

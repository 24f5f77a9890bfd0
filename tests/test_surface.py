"""Ground-truth surfaces of MuJoCo bodies and their yaw symmetry (`mt3.sim.surface`)."""
import mujoco
import numpy as np

from mt3.geometry import se3
from mt3.sim import surface


def _body(parts, pos=(0.5, -0.2, 0.1), yaw=0.7):
    """A model with one free-standing body at (pos, yaw) made of `parts`: (type, size, geom offset)."""
    spec = mujoco.MjSpec()
    q = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    body = spec.worldbody.add_body(name="obj", pos=list(pos), quat=q)
    for kind, size, offset in parts:
        body.add_geom(type=kind, size=list(size), pos=list(offset))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geoms = np.arange(model.ngeom)
    T = se3.make_4dof(*pos, yaw)
    return model, data, geoms, T


G = mujoco.mjtGeom


def test_yaw_symmetry_orders_of_simple_bodies_in_their_own_frame():
    for parts, order in [
        ([(G.mjGEOM_CYLINDER, (0.03, 0.05, 0), (0, 0, 0.05))], 0),                 # a can
        ([(G.mjGEOM_BOX, (0.03, 0.03, 0.02), (0, 0, 0.02))], 4),                  # a square block
        ([(G.mjGEOM_BOX, (0.05, 0.03, 0.02), (0, 0, 0.02))], 2),                  # a brick
        ([(G.mjGEOM_CYLINDER, (0.03, 0.05, 0), (0, 0, 0.05)),
          (G.mjGEOM_BOX, (0.01, 0.004, 0.02), (0.04, 0, 0.05))], 1),              # a mug with its handle
    ]:
        model, data, geoms, T = _body(parts)
        assert surface.symmetry_order(model, data, geoms, surface.mesh_hulls(model, geoms), T) == order


def test_surface_sample_lies_on_the_body_in_its_frame():
    model, data, geoms, T = _body([(G.mjGEOM_CYLINDER, (0.03, 0.05, 0), (0, 0, 0.05))])
    pts = surface.surface_sample(model, data, geoms, {}, T, 0.002)
    radius, z = np.hypot(pts[:, 0], pts[:, 1]), pts[:, 2]
    assert len(pts) > 1000
    assert np.all(radius <= 0.0305) and np.all((z >= -0.0005) & (z <= 0.1005))
    side = (z > 0.005) & (z < 0.095)
    assert np.all(radius[side] > 0.026)                    # the boundary only, not the inside
    # The same body read in the world frame is elsewhere: the frame matters.
    world = surface.surface_sample(model, data, geoms, {}, np.eye(4), 0.002)
    assert np.allclose(world.mean(0), se3.apply(T, np.array([[0, 0, 0.05]]))[0], atol=0.003)


def test_max_cells_coarsens_the_grid_of_a_large_body():
    model, data, geoms, T = _body([(G.mjGEOM_BOX, (0.2, 0.15, 0.1), (0, 0, 0.1))])
    assert surface.symmetry_order(model, data, geoms, {}, T, max_cells=2e5) == 2


def test_a_worlds_target_has_its_bodys_symmetry_about_its_own_pose():
    """`SimWorld.symmetry_order` reads the object's body (its children included) at its pose in the scene."""
    from mt3.sim.objects.base import BOX, CYLINDER, add_geom
    from mt3.sim.scene import TABLE_HEIGHT, SceneObject
    from mt3.sim.world import build_world

    def can(body, prefix):
        add_geom(body, f"{prefix}body", CYLINDER, (0.03, 0.05), (0, 0, 0.05))

    def mug(body, prefix):
        can(body, prefix)
        add_geom(body, f"{prefix}handle", BOX, (0.01, 0.004, 0.02), (0.04, 0, 0.05))

    world = build_world([SceneObject("can", can, se3.make_4dof(0.6, 0.1, TABLE_HEIGHT, 0.9)),
                         SceneObject("mug", mug, se3.make_4dof(0.6, -0.1, TABLE_HEIGHT, -0.4))])
    try:
        assert world.symmetry_order("can") == 0 and world.symmetry_order("mug") == 1
    finally:
        world.close()

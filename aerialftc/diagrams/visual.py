"""Meshcat: the mission scene (field outline, planned path, sample points) and flight replays.

The Meshcat instance is always passed in (only the CLI or a notebook calls ``StartMeshcat``).
A replay is recorded from a saved :class:`~aerialftc.diagrams.flight.FlightLog`: a plant-only
diagram (the same MultibodyPlant geometry: body, rotors, arm links) is posed at the logged
states and published into a Meshcat recording, so ``fly --meshcat`` and ``aerialftc replay``
share one implementation and the flight itself runs without visualisation cost.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder

from aerialftc.frames import POSE, rh_euler
from aerialftc.systems.plant import add_plant


def draw_mission(meshcat, scenario, log=None) -> None:
    """Field outline, planned path and sample points (coverage missions); the reference path."""
    wp = scenario.mission.waypoints
    path = np.asarray(wp[:, 1:4]).T
    meshcat.SetLine("/mission/planned_path", path, 2.0, Rgba(0.1, 0.4, 0.9, 1.0))
    spec = scenario.mission.coverage
    if spec is not None:
        v = np.asarray(spec.field.vertices, dtype=float)
        ring = np.vstack([v, v[:1]])
        outline = np.vstack([ring.T, np.zeros(len(ring))])
        meshcat.SetLine("/mission/field", outline, 3.0, Rgba(0.1, 0.6, 0.1, 1.0))
        for i, p in enumerate(spec.sample_points):
            name = f"/mission/samples/{i}"
            meshcat.SetObject(name, Sphere(0.05), Rgba(0.9, 0.1, 0.1, 1.0))
            meshcat.SetTransform(name, RigidTransform(p))
            stem = np.array([[p[0], p[0]], [p[1], p[1]], [0.0, p[2]]])
            meshcat.SetLine(f"/mission/samples/{i}_stem", stem, 1.0, Rgba(0.2, 0.5, 0.1, 1.0))
    if log is not None and len(log.t):
        flown = log.signals["state"][:, 0:3].T
        meshcat.SetLine("/mission/flown_path", flown, 1.5, Rgba(0.9, 0.5, 0.1, 1.0))
    # look at the whole mission from behind and above its start
    lo, hi = path.min(axis=1), path.max(axis=1)
    center = 0.5 * (lo + hi)
    size = max(float(np.max(hi - lo)), 1.0)
    meshcat.SetCameraPose(center + np.array([-0.9, -0.9, 0.8]) * size, center)


def record_replay(meshcat, scenario, log, *, rate_hz: float = 30.0):
    """Publish the logged flight into a Meshcat recording; returns the visualizer.

    Call ``meshcat.StaticHtml()`` afterwards for a standalone replay file.
    """
    b = DiagramBuilder()
    h = add_plant(b, scenario.vehicle, time_step=0.0)
    vis = MeshcatVisualizer.AddToBuilder(
        b, h.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / rate_hz)
    )
    diagram = b.Build()
    ctx = diagram.CreateDefaultContext()
    plant_ctx = h.plant.GetMyMutableContextFromRoot(ctx)
    vis_ctx = vis.GetMyContextFromRoot(ctx)
    body = h.plant.GetBodyByName("quadrotor")
    n_arm = h.layout.n_arm
    joints = [h.plant.GetJointByName(f"joint{i + 1}") for i in range(n_arm)]
    pose = log.signals["state"][:, POSE]
    arm = log.signals.get("arm_state")
    if len(log.t) == 0:
        return vis
    step = max(1, int(round((1.0 / rate_hz) / np.median(np.diff(log.t))))) if len(log.t) > 1 else 1
    vis.StartRecording(set_transforms_while_recording=False)
    for k in range(0, len(log.t), step):
        ctx.SetTime(float(log.t[k]))
        X = RigidTransform(RollPitchYaw(rh_euler(pose[k, 3:6])), pose[k, 0:3])
        h.plant.SetFreeBodyPose(plant_ctx, body, X)
        for i, joint in enumerate(joints):
            joint.set_angle(plant_ctx, float(arm[k, i]))
        vis.ForcedPublish(vis_ctx)
    vis.StopRecording()
    vis.PublishRecording()
    return vis

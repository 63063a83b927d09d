"""Meshcat: the mission scene (field outline, planned path, sample points) and flight replays.

The Meshcat instance is always passed in (only the CLI or a notebook calls ``StartMeshcat``).
A replay is recorded from a saved :class:`~aerialftc.diagrams.flight.FlightLog`: a plant-only
diagram (the same MultibodyPlant geometry: body, rotors, arm links) is posed at the logged
states and published into a Meshcat recording, so ``fly --meshcat`` and ``aerialftc replay``
share one implementation and the flight itself runs without visualisation cost.

So that a viewer can follow the vehicle over a whole field, the replay adds a **marker** (a
magenta ball on a thin stem above the vehicle, sized to the mission so that it stays visible
when zoomed out to the field) and :func:`replay_html` adds a **chase view** to the standalone
page: each frame the orbit target and the camera move with the marker, so the vehicle stays in
the centre of the view while the viewer can still orbit and zoom (the "follow vehicle" box in
the controls panel turns it off). The camera starts behind and above the vehicle's first pose.
On the ball a **heading vane** (a cyan bar along the body's x axis, projected on the ground
plane) turns with the vehicle's heading, so that a reduced-attitude spin (about 3 Hz after a
total rotor loss) is visible from the field's chase distance, where the vehicle itself is a few
dozen pixels wide and four-fold symmetric. A replay can be cut to a window (``start``, ``stop``;
``aerialftc replay --from --to``): its clock then starts at ``start``.
"""

from __future__ import annotations

import json

import numpy as np
from pydrake.geometry import Box, Cylinder, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from aerialftc.frames import POSE, rh_euler, rotation_body_to_world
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
    # look at the whole mission from behind and above its start (a replay then moves in close)
    lo, hi = path.min(axis=1), path.max(axis=1)
    center = 0.5 * (lo + hi)
    size = max(float(np.max(hi - lo)), 1.0)
    meshcat.SetCameraPose(center + np.array([-0.9, -0.9, 0.8]) * size, center)


MARKER_PATH = "/replay/vehicle_marker"
MARKER_RGBA = (1.0, 0.0, 1.0, 1.0)  # magenta: no other object of the scene has it
VANE_RGBA = (0.0, 0.9, 0.9, 1.0)  # cyan: the heading vane, likewise unique in the scene
VANE_LENGTH = (3.0, 0.75)  # from the ball's centre: the longer of 3 ball radii, 0.75 spans
CHASE_DIRECTION = np.array([-0.6, -0.6, 0.5])  # behind-left and above the start, unit-ish


def _mission_extent(scenario, log) -> float:
    """Largest side (m) of the box holding the planned and the flown path."""
    pts = [np.asarray(scenario.mission.waypoints, dtype=float)[:, 1:4]]
    if len(log.t):
        pts.append(np.asarray(log.signals["state"][:, 0:3], dtype=float))
    pts = np.vstack(pts)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    return float(np.max(pts.max(axis=0) - pts.min(axis=0))) if len(pts) else 0.0


def _vehicle_span(vehicle) -> float:
    """Rotor-to-rotor diagonal plus the arm's reach (m): the size of the vehicle."""
    reach = sum(vehicle.arm.link_lengths) if vehicle.arm is not None else 0.0
    return 2.0 * float(np.hypot(vehicle.l_s, vehicle.l_f)) + reach


def marker_geometry(scenario, log) -> tuple[float, float, float]:
    """(ball radius, ball height above the vehicle, chase distance), all in m.

    The ball is 1 % of the mission's extent (at least 0.12 of the vehicle's span), so that from a
    view of the whole field it is still several pixels wide; it floats above the vehicle so that
    it does not hide it. The chase camera starts 8 spans away (at least 10 % of the extent).
    """
    span = _vehicle_span(scenario.vehicle)
    extent = _mission_extent(scenario, log)
    radius = max(0.01 * extent, 0.12 * span)
    return radius, span + 2.0 * radius, max(8.0 * span, 0.1 * extent)


def heading(pose) -> np.ndarray:
    """(N,) heading (rad) of the body's x axis on the ground plane, from (N, 6) logged poses
    (X, Y, Z, roll, pitch, yaw in the thesis's angles): the world yaw of that axis through eq
    2.11's rotation, defined at any tilt short of the axis standing vertical; NaN where the pose
    is not finite."""
    e = np.asarray(pose, dtype=float)[:, 3:6]
    ok = np.all(np.isfinite(e), axis=1)
    out = np.full(len(e), np.nan)
    if ok.any():
        x = rotation_body_to_world(e[ok])[:, :, 0]
        out[ok] = np.arctan2(x[:, 1], x[:, 0])
    return out


def replay_window(log, start, stop) -> np.ndarray:
    """Indices of the log's samples in [start, stop] (either end None: the log's own)."""
    t = np.asarray(log.t, dtype=float)
    lo = -np.inf if start is None else float(start)
    hi = np.inf if stop is None else float(stop)
    if len(t) and (lo > t[-1] or hi < t[0] or lo > hi):
        raise ValueError(f"the replay window [{lo:g}, {hi:g}] s holds no sample of the flight "
                         f"({t[0]:g} to {t[-1]:g} s)")  # fmt: skip
    return np.nonzero((t >= lo) & (t <= hi))[0]


def record_replay(meshcat, scenario, log, *, rate_hz: float = 30.0, start=None, stop=None):
    """Publish the logged flight into a Meshcat recording; returns the visualizer.

    ``start``/``stop`` (s, flight time) cut the replay to a window; the recording's clock starts
    at the window's first sample. Call ``meshcat.StaticHtml()`` afterwards for a standalone
    replay file.
    """
    keep = replay_window(log, start, stop)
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
    pose = log.signals["state"][keep][:, POSE]
    arm = log.signals.get("arm_state")
    arm = None if arm is None else arm[keep]
    t = np.asarray(log.t, dtype=float)[keep]
    if len(t) == 0:
        return vis
    radius, height, _ = marker_geometry(scenario, log)
    colour = Rgba(*MARKER_RGBA)
    meshcat.SetObject(f"{MARKER_PATH}/ball", Sphere(radius), colour)
    meshcat.SetTransform(f"{MARKER_PATH}/ball", RigidTransform([0.0, 0.0, height]))
    stem = height - radius
    meshcat.SetObject(f"{MARKER_PATH}/stem", Cylinder(0.15 * radius, stem), colour)
    meshcat.SetTransform(f"{MARKER_PATH}/stem", RigidTransform([0.0, 0.0, 0.5 * stem]))
    span = _vehicle_span(scenario.vehicle)
    length = max(VANE_LENGTH[0] * radius, VANE_LENGTH[1] * span)
    width = max(0.35 * radius, 0.06 * span)
    vane = f"{MARKER_PATH}/vane"
    meshcat.SetObject(f"{vane}/bar", Box(length, width, width), Rgba(*VANE_RGBA))
    meshcat.SetTransform(f"{vane}/bar", RigidTransform([0.5 * length, 0.0, 0.0]))
    psi = heading(pose)
    meshcat.SetTransform(MARKER_PATH, RigidTransform(np.asarray(pose[0, 0:3], dtype=float)))
    meshcat.SetTransform(vane, _vane_pose(psi[0], height))
    first = chase_pose(scenario, log, start=start, stop=stop)
    if first is not None:  # the chase view's start (replay_html's script places it likewise)
        meshcat.SetCameraPose(first[1], first[0])
    step = max(1, int(round((1.0 / rate_hz) / np.median(np.diff(t))))) if len(t) > 1 else 1
    vis.StartRecording(set_transforms_while_recording=False)
    animation = vis.get_mutable_recording()
    for k in range(0, len(t), step):
        ctx.SetTime(float(t[k] - t[0]))
        X = RigidTransform(RollPitchYaw(rh_euler(pose[k, 3:6])), pose[k, 0:3])
        h.plant.SetFreeBodyPose(plant_ctx, body, X)
        for i, joint in enumerate(joints):
            joint.set_angle(plant_ctx, float(arm[k, i]))
        vis.ForcedPublish(vis_ctx)
        if np.all(np.isfinite(pose[k, 0:3])):  # the marker stays upright, on the vehicle
            frame = animation.frame(float(t[k] - t[0]))
            animation.SetTransform(frame, MARKER_PATH, RigidTransform(pose[k, 0:3]))
            if np.isfinite(psi[k]):
                animation.SetTransform(frame, vane, _vane_pose(psi[k], height))
    vis.StopRecording()
    vis.PublishRecording()
    return vis


def _vane_pose(psi: float, height: float) -> RigidTransform:
    """The vane's frame: turned by the heading ``psi`` about the vertical, at the ball."""
    return RigidTransform(RotationMatrix.MakeZRotation(float(psi)), [0.0, 0.0, height])


# Each frame: move the orbit target and the camera by the marker's displacement (in the camera's
# parent frame, the one OrbitControls works in), so the view follows the vehicle and the viewer
# can still orbit and zoom around it. The page applies its commands asynchronously and the
# marker's first pose before the camera's target, so the script waits for the marker to reach
# its first pose and places the camera itself (the pose Drake's SetCameraPose also sends):
# following from the marker's default pose at the origin would add the start point to the
# camera's offset (the view then depends on where the flight starts, 9 m off for the farm).
_CHASE_SCRIPT = """
<script>
(function () {
  const path = %(path)s;
  const start = %(start)s, eye = %(eye)s;  // world (z up), m
  const state = {"follow vehicle": true};
  let last = null;
  function local(camera, v) {  // a world point in the camera's parent frame
    const p = camera.position.clone().set(v[0], v[1], v[2]);
    viewer.scene.updateMatrixWorld(true);
    viewer.scene.localToWorld(p);
    return camera.parent.worldToLocal(p);
  }
  function follow() {
    requestAnimationFrame(follow);
    if (typeof viewer === "undefined" || !viewer.camera || !viewer.controls) { return; }
    if (!state.added && viewer.gui) { viewer.gui.add(state, "follow vehicle"); state.added = true; }
    const node = viewer.scene_tree.find(path);
    const camera = viewer.camera;
    if (!node || !node.object || !camera.parent) { return; }
    node.object.updateMatrixWorld(true);
    const p = node.object.getWorldPosition(camera.position.clone());
    camera.parent.worldToLocal(p);
    if (last === null) {
      const first = local(camera, start);
      if (p.distanceTo(first) > 1e-3) { return; }  // first pose not applied yet (1 mm: float32)
      viewer.controls.target.copy(first);
      camera.position.copy(local(camera, eye));
      viewer.controls.update();
      viewer.set_dirty();
    } else if (state["follow vehicle"]) {
      const d = p.clone().sub(last);
      if (d.lengthSq() > 0) {
        viewer.controls.target.add(d);
        camera.position.add(d);
        viewer.set_dirty();
      }
    }
    last = p;
  }
  requestAnimationFrame(follow);
})();
</script>
"""


def chase_pose(scenario, log, *, start=None, stop=None):
    """The chase view's first (target, camera) as world points (m): the vehicle's first pose of
    the replay window and the point ``chase`` m behind-left and above it; None for a window
    with no finite pose."""
    keep = replay_window(log, start, stop)
    pos = np.asarray(log.signals["state"], dtype=float)[keep][:, 0:3]
    pos = pos[np.all(np.isfinite(pos), axis=1)]
    if len(pos) == 0:
        return None
    chase = marker_geometry(scenario, log)[2]
    return pos[0], pos[0] + chase * CHASE_DIRECTION


def replay_html(meshcat, scenario, log, *, start=None, stop=None) -> str:
    """The standalone replay page (``meshcat.StaticHtml()``) with the chase view added, for the
    flight (and window) that :func:`record_replay` published."""
    html = meshcat.StaticHtml()
    path = json.dumps([p for p in MARKER_PATH.split("/") if p])
    pose = chase_pose(scenario, log, start=start, stop=stop)
    if pose is None:  # nothing to follow
        return html
    target, eye = (json.dumps([float(v) for v in x]) for x in pose)
    script = _CHASE_SCRIPT % {"path": path, "start": target, "eye": eye}
    i = html.rfind("</body>")
    return html[:i] + script + html[i:] if i >= 0 else html + script

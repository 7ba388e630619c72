"""Controllers described in TOML or a mapping, built with one call.

A file, every key shown (all optional except ``scene`` and ``tasks``)::

    scene = "ur5e"            # a name of qpik.scenes.names(), or a model file: MJCF
                              # "arm.xml" or URDF "arm.urdf" (relative to this file's
                              # folder; for a mapping, to cwd)
    meshdir = "meshes"        # a model file's meshes, if not where the file says
    backend = "daqp"          # a name of qpik.backends.available(); default "daqp"
    damping = 0.01            # λ (task units per rad/s); default qpik.damping.DEFAULT_DAMPING
    limit_mode = "qp"         # "qp" | "clip" | "scale"; default "qp"
    dt = 0.002                # control period (s); default 0.002
    start = "home"            # keyframe of the initial configuration; default: a
                              # shipped scene's home keyframe (qpik.scenes.facts),
                              # else "home" if the model has it, else its qpos0
    fallback = "clip"         # omit to raise qpik.SolverError on a backend failure
    always_qp = false         # "qp" mode: call the backend even when not needed
    curvature = 1.0           # κ of the Solver's curvature term (0: plain DLS)
    singular_tasks = ["tool"] # task names adaptive damping and diagnostics read;
                              # default: the frame tasks
    constraints = ["tool"]    # task names met exactly (Solver(constraints=...))
    primary = ["tool"]        # or: the first priority level (Solver(primary=...))

    [damping]                 # instead of a number, one of:
    type = "manipulability"   # lambda_max (required), w0 (required)
    # type = "sigma"          # lambda_max (required), epsilon (required)
    # type = "constant"       # lambda (required)

    [backend_settings]        # the backend's own settings, checked when loading
    eps_abs = 1e-7            # e.g. for osqp; a wrong name lists the valid ones

    [[tasks]]                 # one table per task, in order
    type = "FrameTask"        # FrameTask | PostureTask | DampingTask
    name = "tool"             # controller.tasks["tool"]; default "<type><index>",
                              # e.g. "FrameTask0"; names must be unique
    frame_name = "attachment_site"  # required (a shipped scene's tool frame:
                              # qpik.scenes.facts(scene).tool_frame)
    frame_type = "site"       # "site" | "body" | "geom"
    position_cost = 1.0       # 1/m, a number or 3 numbers
    orientation_cost = 1.0    # 1/rad, a number or 3 numbers (0: position only)
    gain = 1.0                # 1/s
    [[tasks]]
    type = "PostureTask"
    cost = 0.01               # required; a number or nv numbers
    gain = 1.0                # 1/s
    target = "home"           # a keyframe or nq numbers; default: the start
    include_free_joints = false  # true: a floating base's six dofs pulled back too
    [[tasks]]
    type = "DampingTask"
    cost = 0.001              # required; a number or nv numbers

    [[limits]]                # omitted: ConfigurationLimit + VelocityLimit (scene's)
    type = "VelocityLimit"    # limits = 2.0 | [nv numbers] | {joint = value} (rad/s);
                              # omitted: the model's custom numeric "velocity_limits"
    [[limits]]
    type = "ConfigurationLimit"   # gain, margin
    [[limits]]
    type = "AccelerationLimit"    # limits (rad/s², required)
    [[limits]]
    type = "CollisionAvoidanceLimit"  # geom_pairs (required): "all" (every pair of
                              # qpik.limits.collision_pairs) or [[["a", "b"], ["floor"]]]
                              # (pairs of geom-name groups); gain, minimum_distance_from_
                              # collisions, collision_detection_distance (m),
                              # bound_relaxation, max_separation_speed (m/s)
    [[limits]]
    type = "FrameVelocityLimit"   # frame_name (required), frame_type, max_linear (m/s),
                              # max_angular (rad/s)

Every mistake raises :class:`~qpik.ConfigError` whose message starts with the key
where it is (``scene``, ``tasks[1].name``, ``tasks[0].frame_type``, ``damping.w0``,
``limits[0].limits``, ``backend_settings``, ...) and keeps the original reason (valid
choices included). Nothing is built before the whole description has been checked
(``qpik.controller_file.schema``); then the objects are built in the order of the file.
A FrameTask starts with its target at the frame's current pose and a PostureTask at the
start configuration.
"""

from .builder import load_controller, load_solver, read_toml

__all__ = ["load_controller", "load_solver", "read_toml"]

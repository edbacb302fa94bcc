"""Benchmarks of the JOG step, its parts, three baselines and its scaling (issue 5).

Usage::

    python benchmarks/bench.py [--quick] [--json FILE] [--only NAMES] [--list]
                               [--unset-openblas-coretype] [--profile]

Every case runs in its own Python process (a fresh interpreter: no shared caches or state),
one after the other. A case times a callable over a set of configurations recorded along a
short run of the ``seed`` scenario (its script, a few steps per segment), in batches of about
1 ms; a sample is the mean time per call of one batch, and the table gives the median and
the spread of the samples (IQR p25-p75 and p10-p90) in microseconds. The garbage collector is
left on (as in a control loop); the per-call loop overhead (about 0.05 us) is not subtracted.

Cases (``--list``):

- ``step``: the full ``JogController.step`` of the seed scenario (13 DoF, its 2 obstacles,
  null-space term on, damping and limits checked, the 3D safety layer on);
- ``step.no3d``: the same step with the 3D safety layer off (``safety=None``);
- ``part.*``: the pieces of the general path's step (``robin_pin.jog.general``; the step
  above is one compiled call, ``src/robin_core/step.cpp``, that does the same work in C++),
  called on the same inputs. In the sum: Pinocchio's kinematics
  (``computeJointJacobians`` + ``updateFramePlacements`` from Python), the compiled plan
  (``JogController._developed_view_kernel``: input checks, developed view and its
  Jacobian, objective gradient, damped solve, null space and limits in one call) and the
  Newton corrector (``_correct``: a forward-kinematics pass and a compiled correction
  each). Not in the sum, the plan's own pieces, each called
  alone from Python (so each pays a call, ~0.3-0.5 us, that the plan pays once): the
  developed view (``lwa_jacobians`` + ``developed_view_stack``, eq. 19-21), the objective
  gradient (``objective_kernel``, eq. 23-30), the solve (``solver.solve``), and for
  comparison the six ``pin.getFrameJacobian`` calls (task frame and points) that the
  uncompiled step made.
  ``other`` = step - the sum: negative when the one-call step is faster than the general
  path's pieces;
- ``baseline.matlab``: the report's method in plain numpy (``matlab_style.py``);
- ``baseline.cpp``: the same seed step compiled, ``seed_step/seed_step.cpp`` (C++: Pinocchio's
  kinematics, Eigen for the rest; no 3D layer, damping or limits), called from Python once per
  input as the step is; built on first use into a cache folder (``seed_step/build.py``) when
  the bench extra's nanobind, cmeel-eigen, cmake and ninja are installed;
- ``baseline.cpp.inner``: the same C++ step timed in C++ (``SeedStep.time_steps``: batches of
  ~1 ms over the same inputs, steady_clock; no Python call in the time);
- ``baseline.pink``: ``configuration.update`` + ``FrameTask.set_target`` + one
  ``pink.solve_ik`` (FrameTask on ``ee`` + PostureTask, model limits) on the same robot,
  when pink and a QP solver are importable (``pip install -e ".[bench]"``);
- ``obstacles.N``: the step with N obstacles scattered over the developed view, a quarter of
  them placed on the arm's extremal points or links so that their terms are active (3D
  layer off: as 3D inlets those would contain the arm);
- ``dof.N``: the step of a full ROBIN with N = 7 + 2 cells joints (seed obstacles).

The results go to a JSON file (default ``benchmarks/results.json``, not committed). Speed is
measured, never asserted. On CPUs where OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are set, a
current numpy runs slower kernels; ``--unset-openblas-coretype`` removes both from the case
processes' environment only, and the machine section records the kernel in use.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_JSON = HERE / "results.json"
SEED_STEP = HERE / "seed_step"
OBSTACLE_COUNTS = (0, 2, 8, 32, 128)
CELLS = (3, 6, 9, 18)
OPENBLAS_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
PARTS = (
    "kinematics",
    "plan",
    "correct",
    "developed_view",
    "objective_gradient",
    "solve",
    "frame_jacobians",
)
#: The parts the general path's step calls (the one-call compiled step does the same work
#: in C++; the others are pieces of the plan, or for comparison).
IN_STEP = ("kinematics", "plan", "correct")
#: How many inputs of a step case hit each branch (position_limited re-solves).
FLAGS = ("velocity_scaled", "null_space_scaled", "position_limited", "damped")


def case_names() -> list[str]:
    return [
        "step",
        "step.no3d",
        *(f"part.{p}" for p in PARTS),
        "baseline.matlab",
        "baseline.cpp",
        "baseline.cpp.inner",
        "baseline.pink",
        *(f"obstacles.{n}" for n in OBSTACLE_COUNTS),
        *(f"dof.{7 + 2 * c}" for c in CELLS),
    ]


# ---------------------------------------------------------------------------------------
# worker side: one case in this process
# ---------------------------------------------------------------------------------------
def measure(fn, count: int, budget: float, quick: bool) -> dict:
    """Time ``fn(i)`` for i cycling over ``count`` inputs: batches of ~1 ms for ``budget`` s."""
    warm_until = time.perf_counter() + min(0.2 * budget, 0.3)
    calls = 0
    start = time.perf_counter()
    while calls < count or time.perf_counter() < warm_until:
        fn(calls % count)
        calls += 1
    per_call = (time.perf_counter() - start) / calls
    batch = max(1, round(1e-3 / per_call))
    min_samples = 10 if quick else 30
    samples: list[float] = []
    gc.collect()
    i = 0
    end = time.perf_counter() + budget
    clock = time.perf_counter_ns
    while len(samples) < min_samples or (time.perf_counter() < end and len(samples) < 20000):
        t0 = clock()
        for _ in range(batch):
            fn(i % count)
            i += 1
        samples.append((clock() - t0) / batch / 1e3)
    return sample_statistics(samples, batch, i, count)


def sample_statistics(samples: list[float], batch: int, calls: int, count: int) -> dict:
    """The table's statistics of per-batch mean times ``samples`` [us]."""
    quartiles = statistics.quantiles(samples, n=4, method="inclusive")
    deciles = statistics.quantiles(samples, n=10, method="inclusive")
    return {
        "median_us": statistics.median(samples),
        "min_us": min(samples),
        "p10_us": deciles[0],
        "p25_us": quartiles[0],
        "p75_us": quartiles[2],
        "p90_us": deciles[8],
        "samples": len(samples),
        "batch": batch,
        "calls": calls,
        "inputs": count,
    }


def seed_setup(cells: int = 3, quick: bool = False):
    """Scenario, robot, controller and the (q, xdot) inputs along a short seed run."""
    import numpy as np

    import robin_pin
    from robin_pin.scenario import load_scenario

    scenario = load_scenario("seed")
    if cells == 3:
        robot = scenario.load_robot()
    else:
        robot = robin_pin.load("full", cells=cells, **scenario.robot_parameters)
    runner = scenario.controller(robot)
    q = scenario.start_configuration(robot, runner)
    steps, stride = (20, 5) if quick else (50, 10)
    inputs = []
    for segment in scenario.script:
        xdot = np.zeros(runner.dim)  # the script's l, z, h, alpha; tilt held
        xdot[: len(segment.xdot)] = segment.xdot
        for k in range(steps):
            if k % stride == 0:
                inputs.append((q.copy(), xdot.copy()))
            q = runner.step(q, xdot, scenario.dt).q
    return scenario, robot, scenario.controller(robot), inputs


def scattered_obstacles(count: int, controller, inputs, radius: float, seed: int = 5):
    """``count`` obstacles: a quarter on the extremal points / links along the run (active
    terms), the rest uniform over l in [-pi R, pi R) and z in [-0.5, 1.5] m."""
    import numpy as np

    from robin_pin import Inlet

    rng = np.random.default_rng(seed)
    margin = controller.objective_function.margin
    points = [controller.objective_terms(q).points for q, _ in inputs]  # (P, 3) each
    near = math.ceil(count / 4)
    out = []
    for j in range(count):
        r = float(rng.uniform(0.02, 0.06))
        if j < near:
            pts = points[int(rng.integers(len(points)))]
            i = int(rng.integers(len(pts) - 1))
            t = 0.0 if j % 2 == 0 else 0.5  # a point, or the middle of a link
            centre = (1 - t) * pts[i, :2] + t * pts[i + 1, :2]
            angle = rng.uniform(0, 2 * math.pi)
            offset = rng.uniform(0.3, 0.8) * (r + margin)
            l = centre[0] + offset * math.cos(angle)
            z = centre[1] + offset * math.sin(angle)
            l = (l + math.pi * radius) % (2 * math.pi * radius) - math.pi * radius
        else:
            l = float(rng.uniform(-math.pi * radius, math.pi * radius))
            z = float(rng.uniform(-0.5, 1.5))
            r = float(rng.uniform(0.02, 0.08))
        out.append(Inlet(float(l), float(z), r))
    return out


def active_pairs(controller, inputs) -> float:
    """Mean number of (point or link, obstacle) pairs within reach (clearance < margin)."""
    if not controller.objective_function.obstacles:
        return 0.0
    margin = controller.objective_function.margin
    counts = []
    for q, _ in inputs:
        terms = controller.objective_terms(q)
        counts.append(
            int((terms.point_clearance < margin).sum() + (terms.link_clearance < margin).sum())
        )
    return float(sum(counts) / len(counts))


def step_case(controller, inputs, dt, budget, quick, info):
    flags = dict.fromkeys(FLAGS, 0)
    for q, xdot in inputs:
        s = controller.step(q, xdot, dt)
        flags["velocity_scaled"] += s.velocity_scale < 1.0
        flags["null_space_scaled"] += s.null_space_scale < 1.0
        flags["position_limited"] += bool(s.limited_joints)
        flags["damped"] += s.damping > 0.0
    info["flags"] = {k: int(v) for k, v in flags.items()}
    info["corrector"] = getattr(controller, "corrector", None)
    info["nq"] = controller.model.nq
    info["obstacles"] = len(controller.objective_function.obstacles)
    info["points"] = len(controller.points)
    step, reset = controller.step, controller.reset

    def fn(i):  # each input a new start: the poses are 10 steps apart, not one run
        q, xdot = inputs[i]
        reset()
        step(q, xdot, dt)

    return measure(fn, len(inputs), budget, quick)


def part_case(name, make_controller, inputs, dt, budget, quick, info):
    """One part of the step on the step's inputs: one controller per input, each holding
    the kinematics (for the corrector: the plan) of its own q, after one step from it."""
    import numpy as np
    import pinocchio as pin

    from robin_pin.jog.settings import _HALF_RANGE2, _MIDDLE, VELOCITY_HEADROOM
    from robin_pin.kinematics import lwa_jacobians
    from robin_pin.objective import objective_kernel
    from robin_pin.solver import solve
    from robin_pin.tasks import developed_view_stack

    controllers = [make_controller() for _ in inputs]
    first = controllers[0]
    if getattr(first, "_stack", None) is None:
        return {"skipped": "the parts follow the compiled developed-view step"}
    model = first.model
    first_point = first._first_point  # the points follow the task frames
    info["in_step"] = name in IN_STEP
    frames = []  # (origins, axes, frame Jacobians) at each input
    for c, (q, xdot) in zip(controllers, inputs, strict=True):
        c.step(q, xdot, dt)  # held references, as in a run
        c._last_q = q.copy()  # the next call continues the run
        c._kinematics(q)
        table, rows = c._placement_table()
        origins, axes = table[rows, 9:12].copy(), table[rows, 6:9].copy()
        frames.append((origins, axes, lwa_jacobians(c.data.J, c._support, origins)))

    if name == "kinematics":
        info["seam"] = "library: pin.computeJointJacobians + pin.updateFramePlacements"

        def fn(i):
            data = controllers[i].data
            pin.computeJointJacobians(model, data, inputs[i][0])
            pin.updateFramePlacements(model, data)

    elif name == "plan":
        info["seam"] = "JogController._developed_view_kernel (private): the compiled plan"
        none = np.zeros(0)

        def fn(i):
            q, xdot = inputs[i]
            controllers[i]._developed_view_kernel(q, xdot, dt, False, none)

    elif name == "correct":
        if not first.corrector:
            return {"skipped": "the corrector is off in this controller"}
        info["seam"] = "JogController._correct (private): FK pass + compiled correction each"
        pairs = zip(controllers, inputs, strict=True)
        plans = [c._plan_developed_view(q, x, dt, None) for c, (q, x) in pairs]

        def fn(i):
            q, states, _, _, jac, solution = plans[i]
            controllers[i]._correct(q, jac, states, solution, dt)

    elif name == "developed_view":
        info["seam"] = "lwa_jacobians + developed_view_stack (eq. 19-21; inside the plan)"

        def fn(i):
            c, (origins, axes, _) = controllers[i], frames[i]
            jacobians = lwa_jacobians(c.data.J, c._support, origins)
            developed_view_stack(jacobians, origins, axes, *c._stack, c._previous, True)

    elif name == "objective_gradient":
        info["seam"] = "objective_kernel (eq. 23-30; inside the plan)"
        arguments = first.objective_function.kernel_arguments
        points = [(o[first_point:], j[first_point:]) for o, _, j in frames]  # the plan's slices

        def fn(i):
            objective_kernel(*points[i], *arguments)

    elif name == "solve":
        info["seam"] = "solver.solve (damped inverse, null space, limits; inside the plan)"
        arguments = first.objective_function.kernel_arguments
        vmax = first.velocity_limit * VELOCITY_HEADROOM
        prepared = []  # the plan's own command K e + xdot and gradient k0 dw/dq
        for c, (q, xdot), (origins, _, jacobians) in zip(controllers, inputs, frames, strict=True):
            c._last_q = q.copy()
            _, _, _, error, jac, plan = c._plan_developed_view(q, xdot, dt, None)
            terms = objective_kernel(origins[first_point:], jacobians[first_point:], *arguments)
            command = (xdot + c.feedback_gain * error) * plan.shrink
            gradient = c.null_space_gain * terms[6]
            if c.joint_limit_gain > 0.0:  # the joint-centring term, as the plan adds it
                middle, half_range2 = c._joints[_MIDDLE], c._joints[_HALF_RANGE2]
                gradient = gradient - c.joint_limit_gain * (q - middle) / half_range2
            prepared.append((q, jac.copy(), command, gradient))

        def fn(i):
            q, jac, command, gradient = prepared[i]
            solve(q, jac, command, gradient, first._locked, first.lower, first.upper, vmax, dt,
                  first.damping_threshold, first.max_damping, first.joint_metric)  # fmt: skip

    elif name == "frame_jacobians":
        ids = [*first._frame_ids, *first._point_ids]
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        info["seam"] = f"library: pin.getFrameJacobian(LWA) of {len(ids)} frames (comparison)"

        def fn(i):
            data = controllers[i].data
            for f in ids:
                pin.getFrameJacobian(model, data, f, lwa)

    else:
        raise SystemExit(f"unknown part {name!r}")
    return measure(fn, len(inputs), budget, quick)


def matlab_case(scenario, controller, inputs, budget, quick, info):
    import robin_pin

    sys.path.insert(0, str(HERE))
    from matlab_style import MatlabStyleJog

    params = {**robin_pin.default_parameters(), **scenario.robot_parameters}
    options = scenario.controller_options
    baseline = MatlabStyleJog(
        params,
        scenario.obstacles,
        options.get("h_star", 0.08),
        height_weights=options.get("height_weights", 1.0),
        obstacle_weights=options.get("obstacle_weights", 1.0),
        margin=options.get("margin", 0.02),
        null_space_gain=options.get("null_space_gain", 1.0),
    )
    info["seam"] = "matlab_style.MatlabStyleJog.step (D-H loop, pinv, python loops)"
    info["nq"] = baseline.n
    step, dt = baseline.step, scenario.dt
    report = [(q, xdot[:4].copy()) for q, xdot in inputs]  # the report's l, z, h, alpha

    def fn(i):
        q, xdot = report[i]
        step(q, xdot, dt)

    return measure(fn, len(inputs), budget, quick)


def seed_step_builder():
    """benchmarks/seed_step/build.py as a module (builds and imports the C++ seed step)."""
    import importlib.util

    if "seed_step_build" in sys.modules:
        return sys.modules["seed_step_build"]
    spec = importlib.util.spec_from_file_location("seed_step_build", SEED_STEP / "build.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["seed_step_build"] = module
    spec.loader.exec_module(module)
    return module


def cpp_case(name, scenario, robot, controller, inputs, budget, quick, info):
    """The C++ seed step: called from Python per input (``baseline.cpp``), or timed in C++
    (``baseline.cpp.inner``) on the same inputs, in batches of ~1 ms as ``measure``."""
    import numpy as np

    builder = seed_step_builder()
    missing = builder.missing_requirements()
    if missing:
        return {"skipped": f"{', '.join(missing)} missing; pip install -e '.[bench]'"}
    options = scenario.controller_options
    keys = ("h_star", "height_weights", "obstacle_weights", "margin", "null_space_gain")
    chosen = {k: options[k] for k in keys if k in options}
    stick = builder.make(robot, scenario.pipe_radius, scenario.obstacles, **chosen)
    info["nq"] = stick.nq
    info["obstacles"] = len(scenario.obstacles)
    info["active_pairs"] = active_pairs(controller, inputs)  # the step's objective, same inputs
    info["points"] = len(stick.frames) - 1
    dt = scenario.dt
    report = [(q, xdot[:4].copy()) for q, xdot in inputs]  # the report's l, z, h, alpha
    if name == "baseline.cpp":
        info["seam"] = "seed_step.SeedStep.step (C++ seed step: Pinocchio, Eigen) from Python"
        step = stick.step

        def fn(i):
            q, xdot = report[i]
            step(q, xdot, dt)

        return measure(fn, len(inputs), budget, quick)
    info["seam"] = "SeedStep.time_steps: the same C++ step timed in C++ (no Python call)"
    qs = np.array([q for q, _ in report])
    xdots = np.array([x for _, x in report])
    count = len(report)
    per_call = min(stick.time_steps(qs, xdots, dt, 5, count))
    batch = max(1, round(1e-3 / per_call))
    warm = max(1, round(min(0.2 * budget, 0.3) / (batch * per_call)))
    stick.time_steps(qs, xdots, dt, warm, batch)
    min_samples = 10 if quick else 30
    repeats = min(20000, max(min_samples, round(budget / (batch * per_call))))
    samples = [s * 1e6 for s in stick.time_steps(qs, xdots, dt, repeats, batch)]
    return sample_statistics(samples, batch, repeats * batch, count)


def pink_case(robot, inputs, dt, budget, quick, info):
    try:
        import pink
        import qpsolvers
        from pink.tasks import FrameTask, PostureTask
    except ImportError as error:
        return {"skipped": f"pink not importable ({error}); pip install -e '.[bench]'"}
    solvers = list(qpsolvers.available_solvers)
    if not solvers:
        return {"skipped": "no QP solver for qpsolvers; pip install 'qpsolvers[daqp]'"}
    solver = "daqp" if "daqp" in solvers else solvers[0]
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    configuration = pink.Configuration(model, data, inputs[0][0])
    ee_task = FrameTask("ee", position_cost=1.0, orientation_cost=1.0)
    posture = PostureTask(cost=1e-3)
    posture.set_target(inputs[0][0])
    tasks = [ee_task, posture]
    # the target of each input: the ee placement at the next input along the run
    targets = []
    for k in range(len(inputs)):
        pin.framesForwardKinematics(model, data, inputs[(k + 1) % len(inputs)][0])
        targets.append(data.oMf[model.getFrameId("ee")].copy())
    info["seam"] = f"pink {pink.__version__}: update + set_target + solve_ik({solver})"
    info["solver"] = solver
    info["available_solvers"] = solvers
    info["nq"] = model.nq

    def fn(i):
        configuration.update(inputs[i][0])
        ee_task.set_target(targets[i])
        pink.solve_ik(configuration, tasks, dt, solver=solver)

    return measure(fn, len(inputs), budget, quick)


def machine_info() -> dict:
    import numpy as np
    import pinocchio

    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "pinocchio": pinocchio.__version__,
        "env": {v: os.environ.get(v) for v in (*OPENBLAS_VARIABLES, "OPENBLAS_NUM_THREADS")},
    }
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu"] = next(
                (line.split(":", 1)[1].strip() for line in f if line.startswith("model name")),
                platform.processor(),
            )
    except OSError:
        info["cpu"] = platform.processor()
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        info["blas"] = f"{blas.get('name')} {blas.get('version')}"
    except Exception:  # numpy < 1.26 has no mode="dicts"
        info["blas"] = "unknown"
    try:
        import threadpoolctl

        info["threadpools"] = [
            {k: p.get(k) for k in ("internal_api", "version", "architecture", "num_threads")}
            for p in threadpoolctl.threadpool_info()
        ]
    except ImportError:
        info["threadpools"] = "threadpoolctl not installed"
    for package in ("pin-pink", "qpsolvers", "daqp"):
        try:
            from importlib.metadata import version

            info[package] = version(package)
        except Exception:
            info[package] = None
    return info


def worker(name: str, budget: float, quick: bool) -> dict:
    if name == "_info":
        return machine_info()
    info: dict = {}
    if name.startswith("dof."):
        cells = (int(name.split(".")[1]) - 7) // 2
        scenario, robot, controller, inputs = seed_setup(cells, quick)
    else:
        scenario, robot, controller, inputs = seed_setup(3, quick)
    dt = scenario.dt
    if name == "step" or name.startswith("dof."):
        stats = step_case(controller, inputs, dt, budget, quick, info)
        info["active_pairs"] = active_pairs(controller, inputs)
    elif name == "step.no3d":  # the same step with the 3D safety layer off
        controller = scenario.controller(robot, safety=None)
        stats = step_case(controller, inputs, dt, budget, quick, info)
        info["seam"] = "the step with safety=None (no 3D layer)"
    elif name.startswith("obstacles."):
        from robin_pin import JogController

        count = int(name.split(".")[1])
        obstacles = scattered_obstacles(count, controller, inputs, scenario.pipe_radius)
        # as scenario.controller(robot), with these obstacles in place of the seed's; without
        # the 3D layer: the case measures the developed-view objective's cost per obstacle,
        # and a quarter of them sit on the arm (as 3D inlets they would contain it)
        controller = JogController(
            robot, scenario.pipe_radius, obstacles, safety=None, **scenario.controller_options
        )
        stats = step_case(controller, inputs, dt, budget, quick, info)
        info["active_pairs"] = active_pairs(controller, inputs)
    elif name.startswith("part."):
        make = lambda: scenario.controller(robot)  # noqa: E731
        stats = part_case(name[5:], make, inputs, dt, budget, quick, info)
    elif name == "baseline.matlab":
        stats = matlab_case(scenario, controller, inputs, budget, quick, info)
    elif name.startswith("baseline.cpp"):
        stats = cpp_case(name, scenario, robot, controller, inputs, budget, quick, info)
    elif name == "baseline.pink":
        stats = pink_case(robot, inputs, dt, budget, quick, info)
    else:
        raise SystemExit(f"unknown case {name!r}")
    return {**info, **stats}


# ---------------------------------------------------------------------------------------
# parent side: run the cases, print the table, write JSON
# ---------------------------------------------------------------------------------------
def select(only: str | None) -> list[str]:
    names = case_names()
    if not only:
        return names
    wanted = [w.strip() for w in only.split(",") if w.strip()]
    chosen = [n for n in names if any(n == w or n.startswith(f"{w}.") for w in wanted)]
    unknown = [w for w in wanted if not any(n == w or n.startswith(f"{w}.") for n in names)]
    if unknown:
        raise SystemExit(f"unknown case(s) {', '.join(unknown)}; --list shows them")
    return chosen


def run_case(name: str, budget: float, quick: bool, env: dict) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), "--worker", name]
    command += ["--budget", repr(budget)] + (["--quick"] if quick else [])
    start = time.perf_counter()
    try:
        done = subprocess.run(
            command, capture_output=True, text=True, env=env, timeout=120 + 10 * budget
        )
    except subprocess.TimeoutExpired:
        return {"error": "timed out"}
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        return {"error": " | ".join(tail) or f"exit code {done.returncode}", "wall_s": wall}
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["wall_s"] = wall
    return result


def _median(results: dict, name: str) -> float | None:
    return results.get(name, {}).get("median_us")


def summarize(results: dict) -> dict:
    summary: dict = {}
    step = _median(results, "step")
    parts = []
    for p in PARTS:  # a part this controller lacks (skipped) or does not call counts 0
        r = results.get(f"part.{p}", {})
        parts.append(0.0 if "skipped" in r or not r.get("in_step", True) else r.get("median_us"))
    if step is not None and all(p is not None for p in parts):
        summary["other_us"] = step - sum(parts)
    for base in ("matlab", "cpp", "cpp.inner", "pink"):
        b = _median(results, f"baseline.{base}")
        if step is not None and b is not None:
            summary[f"step_over_{base.replace('.', '_')}"] = step / b
    pink = _median(results, "baseline.pink")
    if step is not None and pink is not None:
        summary["pink_over_step"] = pink / step
    plain = _median(results, "step.no3d")
    if step is not None and plain is not None:
        summary["step_over_no3d"] = step / plain
    for stat in ("median", "min"):  # the minima resist other processes sharing the CPUs
        key = f"{stat}_us"
        obstacles = {n: results.get(f"obstacles.{n}", {}).get(key) for n in OBSTACLE_COUNTS}
        if obstacles[0] is not None and obstacles[128] is not None:
            summary[f"us_per_obstacle_0_to_128_{stat}"] = (obstacles[128] - obstacles[0]) / 128
        if obstacles[32] is not None and obstacles[128] is not None:
            summary[f"us_per_obstacle_32_to_128_{stat}"] = (obstacles[128] - obstacles[32]) / 96
        dof = {7 + 2 * c: results.get(f"dof.{7 + 2 * c}", {}).get(key) for c in CELLS}
        if dof[13] is not None and dof[43] is not None:
            summary[f"dof_exponent_13_to_43_{stat}"] = math.log(dof[43] / dof[13]) / math.log(
                43 / 13
            )
    return summary


def _fmt(value: float | None, digits: int = 1) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}f}" if value < 1000 else f"{value:.0f}"


def table(results: dict, summary: dict) -> str:
    step = _median(results, "step")
    refs = {"step": step, "matlab": _median(results, "baseline.matlab")}
    refs["cpp"] = _median(results, "baseline.cpp")
    refs["pink"] = _median(results, "baseline.pink")
    head = (
        f"{'case':<22}{'median us':>10}{'IQR us':>16}{'p10-p90 us':>18}{'min':>8}"
        f"{'/step':>8}{'/matlab':>9}{'/cpp':>8}{'/pink':>8}  notes"
    )
    lines = [head, "-" * len(head)]
    rows = list(results.items())
    if "other_us" in summary:
        last_part = max(i for i, (name, _) in enumerate(rows) if name.startswith("part."))
        rows.insert(
            last_part + 1,
            (
                "part.other",
                {
                    "median_us": summary["other_us"],
                    "seam": "step - sum of the parts timed alone (alone they run on warm "
                    "caches, faster than inside the step: an upper bound of the overhead)",
                },
            ),
        )
    for name, r in rows:
        if "median_us" not in r:
            lines.append(f"{name:<22}{r.get('skipped') or 'ERROR: ' + r.get('error', '?')}")
            continue
        m = r["median_us"]
        iqr = f"{_fmt(r['p25_us'])}-{_fmt(r['p75_us'])}" if "p25_us" in r else "-"
        p1090 = f"{_fmt(r['p10_us'])}-{_fmt(r['p90_us'])}" if "p10_us" in r else "-"
        low = _fmt(r.get("min_us"))
        ratios = [_fmt(m / v, 3) if v else "-" for v in refs.values()]
        notes = []
        if "nq" in r and not name.startswith("part."):
            notes.append(f"{r['nq']} DoF")
        if r.get("corrector"):
            notes.append("corrector on")
        if "obstacles" in r:
            notes.append(f"{r['obstacles']} obst, {r.get('active_pairs', 0):.1f} active pairs")
        hit = [f"{k} {v}/{r['inputs']}" for k, v in r.get("flags", {}).items() if v]
        if hit:
            notes.append(", ".join(hit))
        if "seam" in r:
            notes.append(r["seam"])
        if name.startswith("part.") and r.get("in_step") is False:
            notes.append("not in the sum")
        lines.append(
            f"{name:<22}{_fmt(m):>10}{iqr:>16}{p1090:>18}{low:>8}"
            f"{ratios[0]:>8}{ratios[1]:>9}{ratios[2]:>8}{ratios[3]:>8}  {'; '.join(notes)}"
        )
    lines.append("")
    if "step_over_no3d" in summary:
        lines.append(
            f"the 3D safety layer: step / step.no3d = {summary['step_over_no3d']:.2f} "
            "(issue 11's target: at most 1.5)"
        )
    if "step_over_matlab" in summary:
        lines.append(f"step is {1 / summary['step_over_matlab']:.1f}x faster than matlab-style")
    if "step_over_cpp" in summary:
        inner = summary.get("step_over_cpp_inner")
        lines.append(
            f"step / baseline.cpp (the C++ seed step, no 3D layer, called from Python) = "
            f"{summary['step_over_cpp']:.2f} (issue 13's target: at most 2)"
            + (f"; / baseline.cpp.inner (timed in C++) = {inner:.2f}" if inner else "")
        )
    if "step_over_pink" in summary:
        lines.append(f"step costs {summary['step_over_pink']:.2f} of one pink step")
    if "pink_over_step" in summary:
        lines.append(
            f"baseline.pink / step = {summary['pink_over_step']:.1f} "
            "(issue 13's target: at least 12)"
        )
    for stat in ("median", "min"):
        if f"us_per_obstacle_0_to_128_{stat}" in summary:
            lines.append(
                f"cost per obstacle ({stat}s): "
                f"{summary[f'us_per_obstacle_0_to_128_{stat}']:.2f} us (0 -> 128), "
                f"{summary.get(f'us_per_obstacle_32_to_128_{stat}', math.nan):.2f} us (32 -> 128)"
            )
    for stat in ("median", "min"):
        if f"dof_exponent_13_to_43_{stat}" in summary:
            lines.append(
                f"step cost ~ DoF^{summary[f'dof_exponent_13_to_43_{stat}']:.2f} from 13 to 43 "
                f"DoF ({stat}s; 1 = linear)"
            )
    return "\n".join(lines)


def profile(quick: bool) -> None:
    """cProfile of the seed step over the run inputs (printed, sorted by own time)."""
    import cProfile
    import pstats

    scenario, _, controller, inputs = seed_setup(3, quick)
    n = 500 if quick else 5000
    for q, xdot in inputs:
        controller.step(q, xdot, scenario.dt)
    profiler = cProfile.Profile()
    profiler.enable()
    for i in range(n):
        q, xdot = inputs[i % len(inputs)]
        controller.step(q, xdot, scenario.dt)
    profiler.disable()
    print(f"cProfile of {n} JogController.step calls (seed, 13 DoF); times include overhead")
    stats = pstats.Stats(profiler).strip_dirs().sort_stats("tottime")
    stats.print_stats(35)


def build_seed_step(names: list[str]) -> dict:
    """Build the C++ seed step here, before its cases run (once, not inside their timeouts);
    {case: result} for the cases that cannot run (empty when it built or is not wanted)."""
    cases = [n for n in names if n.startswith("baseline.cpp")]
    if not cases:
        return {}
    builder = seed_step_builder()
    if builder.missing_requirements():
        return {}  # the cases say what is missing
    print(f"  seed_step (C++) in {builder.build_dir()} ...", end="", flush=True, file=sys.stderr)
    start = time.perf_counter()
    try:
        builder.build()
    except builder.BuildError as error:
        print(" failed", file=sys.stderr)
        message = " | ".join(str(error).strip().splitlines()[-3:])
        return {case: {"error": f"seed_step build: {message}"} for case in cases}
    print(f" ready ({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short budgets (< 30 s in all)")
    parser.add_argument("--json", type=Path, default=DEFAULT_JSON, help="results file")
    parser.add_argument("--only", help="comma-separated cases or groups (step, part, ...)")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--budget", type=float, help="timing seconds per case")
    parser.add_argument(
        "--unset-openblas-coretype",
        action="store_true",
        help="remove OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE from the case processes",
    )
    parser.add_argument("--profile", action="store_true", help="cProfile the step and exit")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        budget = args.budget if args.budget is not None else 1.0
        print(json.dumps(worker(args.worker, budget, args.quick)))
        return 0
    if args.list:
        print("\n".join(case_names()))
        return 0
    if args.profile:
        profile(args.quick)
        return 0
    budget = args.budget if args.budget is not None else (0.12 if args.quick else 3.0)
    names = select(args.only)
    env = dict(os.environ)
    if args.unset_openblas_coretype:
        for variable in OPENBLAS_VARIABLES:
            env.pop(variable, None)
    set_vars = [v for v in OPENBLAS_VARIABLES if env.get(v)]
    if set_vars:
        print(f"note: {', '.join(set_vars)} set for the cases (slower numpy kernels); see --help")
    started = time.time()
    machine = run_case("_info", 0.0, args.quick, env)
    machine["loadavg_start"] = os.getloadavg()
    if machine["loadavg_start"][0] > 0.5:
        print(
            f"note: load average {machine['loadavg_start'][0]:.2f}: other processes share the "
            "CPUs, so the medians are inflated and the spreads wide"
        )
    results: dict = {}
    prebuilt = build_seed_step(names)
    for name in names:
        print(f"  {name} ...", end="", flush=True, file=sys.stderr)
        if name in prebuilt:  # the C++ seed step did not build: its cases report why
            results[name] = prebuilt[name]
        else:
            results[name] = run_case(name, budget, args.quick, env)
        r = results[name]
        shown = f"{r['median_us']:.1f} us" if "median_us" in r else r.get("skipped", "error")
        print(f" {shown}", file=sys.stderr)
    machine["loadavg_end"] = os.getloadavg()
    summary = summarize(results)
    print(
        f"\n{machine.get('cpu')} ({machine.get('cpus')} CPUs), Python {machine.get('python')}, "
        f"numpy {machine.get('numpy')} ({machine.get('blas')}), pinocchio "
        f"{machine.get('pinocchio')}, pink {machine.get('pin-pink')}; load "
        f"{machine['loadavg_start'][0]:.2f} -> {machine['loadavg_end'][0]:.2f}\n"
    )
    print(table(results, summary))
    elapsed = time.time() - started
    print(f"\n{len(names)} cases in {elapsed:.0f} s; JSON: {args.json}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "machine": machine,
                "settings": {"quick": args.quick, "budget_s": budget, "cases": names},
                "cases": results,
                "summary": summary,
                "elapsed_s": elapsed,
            },
            indent=2,
        )
        + "\n"
    )
    errors = [n for n, r in results.items() if "error" in r]
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())

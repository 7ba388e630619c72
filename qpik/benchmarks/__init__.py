"""Benchmarks (``qpik bench``): qpik timed against mink, a mink loop, TRAC-IK, the
Robotics Toolbox and PlaCo in one run, taking turns; timings are figures, the checks
(``--check``) gate correctness, and ``--markdown FILE`` writes the tables that
``docs/benchmarks.md`` includes.

    cli.py       ``qpik bench``: the per-tick cost of qpik against mink, its tables
    cases.py     the tick bench's scenario: the moving target, each side run tick by tick
    tick_peers.py  the tick bench's second table: PlaCo and qpik's NumPy reference
    replay.py    the tick bench's third table: the reference QPs replayed per backend
    ik.py        ``qpik bench ik``: whole-configuration IK of qpik against its peers
    ik_peers.py  the IK solvers it times, one adapter each (qpik, mink, TRAC-IK, RTB)
    ik_judge.py  how an IK answer is judged: MuJoCo's FK against the tolerances
    targets.py   the IK benches' seeded random reachable poses
    branches.py  ``qpik bench ik --branches``: does solve_ik_all find every branch?
    scale.py     ``qpik bench scale``: lockstep ticks, batch IK and reachability maps
    scale_maps.py  its reachability-map timing (process pool, Ray)
    servo.py     ``qpik bench servo``: a physics step under the joint servo vs mj_step
    report.py    their Markdown tables (``--markdown FILE``) and the run's environment
    checks.py    their checks (``--check``, ``--check-speed``)

Benchmarks and :mod:`qpik.experiments` are applications of the same layer and import
neither each other.
"""

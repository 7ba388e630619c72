"""The README's Python blocks run as written (from the repository root) and do what the
README says they do."""

import re

import numpy as np

from helpers import ROOT

BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def run(block, monkeypatch):
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "README block", "exec"), namespace)
    return namespace


def test_tour_reaches_its_target(monkeypatch):
    (tour,) = [b for b in BLOCKS if "qpik.Controller(" in b and "constraints=" not in b]
    ns = run(tour, monkeypatch)
    p = ns["cfg"].data.site_xpos[ns["model"].site("attachment_site").id]
    assert np.linalg.norm(p - ns["T_world_target"][:3, 3]) < 1e-3  # 4 s at K = 2 /s
    assert ns["sol"].status == "optimal" and ns["ctrl"].ticks == 2000


def test_controllers_from_files_block(monkeypatch):
    (block,) = [b for b in BLOCKS if "load_controller" in b]
    ns = run("import qpik\n" + block, monkeypatch)
    assert ns["sol"].status == "optimal" and ns["tool"] is ns["ctrl"].tasks["tool"]
    assert ns["solver"].backend == "osqp" and ns["ctrl"].dt == 0.002


def test_beyond_boxes_block_holds_the_tool(monkeypatch):
    (block,) = [b for b in BLOCKS if "constraints=[tool]" in b]
    start = "p0 = cfg.data.site('tcp').xpos.copy()\nsol = qpik.Controller"
    ns = run(block.replace("sol = qpik.Controller", start), monkeypatch)
    p = ns["cfg"].data.site("tcp").xpos
    assert np.linalg.norm(p - ns["p0"]) < 1e-5 and ns["sol"].status == "optimal"
    moved = np.abs(ns["cfg"].q - ns["model"].key("home").qpos)
    assert moved.max() > 0.05  # the posture used the null space

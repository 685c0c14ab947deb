"""Kratos (ALM mortar contact) input of the two hemispheres (peer problem ``mortar``).

Generated from the exported :class:`~peers.problems.Case` (same nodes, tets and driven
nodes as tetcontact) and run by ``kratos_driver.py`` in the Kratos venv
(``.venv-peers``, ``make peers``):

- each body: ``SmallDisplacementElement3D4N``, ``LinearElastic3DLaw`` (E, nu of the
  scenario): linear elasticity as tetcontact's mortar run;
- contact: ``ALMContactFrictionless`` (augmented-Lagrangian dual mortar), every
  boundary triangle of both bodies a ``SurfaceCondition3D3N`` of ``Contact_Part``; the
  slave is tetcontact's slave (its summary.json); the ALM penalty and scale factor are
  Kratos's automatic ones (``manual_ALM`` false: from E and the element size); the
  contact geometry on the current configuration, as tetcontact's;
- the flat faces: every DOF prescribed (``AssignVectorVariableProcess``), ball 2's
  ``velocity * t``;
- solver: ``Static``, ``non_linear``, one load step per tetcontact step (``time_step``
  = dt), ``contact_residual_criterion`` with relative and absolute tolerances TOL_REL
  and TOL_ABS (the residual's and the contact's; ``contact_mixed_criterion``, whose
  multiplier-increment check stalled at a ratio of 7.5e2 with the displacement converged
  to 1e-21, ran to MAX_ITERATIONS on the 12 mm smoke meshes and at full size), at most
  MAX_ITERATIONS Newton iterations, no line search; linear solver
  ``LinearSolversApplication.sparse_lu``
  (Eigen SparseLU) on the whole system (``use_mixed_ulm_solver`` false, so the direct
  solver is the one that solves); ``OMP_NUM_THREADS`` threads;
- output: the driven flat face's total REACTION after each step (balances the contact
  force) and the Newton iterations of the step.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from peers.problems import Case

ROOT = Path(__file__).resolve().parents[2]
PYTHON = Path(os.environ.get("TETCONTACT_PEERS_PYTHON", ROOT / ".venv-peers" / "bin" / "python"))
DRIVER = Path(__file__).resolve().parent / "kratos_driver.py"
TOL_REL = 1e-4
TOL_ABS = 1e-9
MAX_ITERATIONS = 30


def available() -> str | None:
    """The Kratos venv's interpreter, or None (no venv or no contact application)."""
    import subprocess

    if not PYTHON.exists():
        return None
    p = subprocess.run([str(PYTHON), "-c",
                        "import KratosMultiphysics.ContactStructuralMechanicsApplication, "
                        "KratosMultiphysics.LinearSolversApplication"],
                       capture_output=True, text=True)
    return str(PYTHON) if p.returncode == 0 else None


def settings(case: Case, slave: str) -> dict:
    """Every setting of the input (for the report)."""
    return {"element": "SmallDisplacementElement3D4N", "law": "LinearElastic3DLaw",
            "contact": "ALMContactFrictionless (dual mortar, augmented Lagrangian)",
            "alm": "automatic penalty and scale factor (manual_ALM false)", "slave": slave,
            "convergence": f"contact_residual_criterion, rel {TOL_REL:g}, abs {TOL_ABS:g}",
            "max_iterations": MAX_ITERATIONS, "line_search": False,
            "linear_solver": "LinearSolversApplication.sparse_lu (Eigen SparseLU)",
            "use_mixed_ulm_solver": False, "steps": case.steps, "time_step": case.dt}


def _block(kind: str, rows: list[str]) -> list[str]:
    return [f"Begin {kind}"] + rows + [f"End {kind.split()[0]}"]


def _sub(name: str, nodes, elements=(), conditions=()) -> list[str]:
    L = [f"Begin SubModelPart {name}", "  Begin SubModelPartNodes"]
    L += [f"    {int(i)}" for i in nodes]
    L += ["  End SubModelPartNodes", "  Begin SubModelPartElements"]
    L += [f"    {int(i)}" for i in elements]
    L += ["  End SubModelPartElements", "  Begin SubModelPartConditions"]
    L += [f"    {int(i)}" for i in conditions]
    L += ["  End SubModelPartConditions", "End SubModelPart"]
    return L


def write_input(case: Case, out: Path, slave: str) -> Path:
    """``mortar.mdpa``, ``materials.json``, ``parameters.json`` under ``out``; returns
    the parameters' path."""
    L = ["Begin ModelPartData", "End ModelPartData"]
    for k in range(len(case.bodies) + 1):  # 0: the contact conditions', k: body k's
        L += [f"Begin Properties {k}", "End Properties"]
    nodes, elems, conds, subs, mats = [], [], [], [], []
    n0 = e0 = c0 = 0
    constraints = []
    for k, b in enumerate(case.bodies, start=1):
        ids = n0 + 1 + np.arange(len(b.points))
        nodes += [f"{i} {x:.17g} {y:.17g} {z:.17g}"
                  for i, (x, y, z) in zip(ids, b.points, strict=True)]
        eids = e0 + 1 + np.arange(len(b.cells))
        elems += [f"{e} {k} " + " ".join(str(int(v)) for v in c)
                  for e, c in zip(eids, b.cells + n0 + 1, strict=True)]
        cids = c0 + 1 + np.arange(len(b.faces))
        conds += [f"{c} 0 " + " ".join(str(int(v)) for v in f)
                  for c, f in zip(cids, b.faces + n0 + 1, strict=True)]
        subs.append((b.name, ids, eids, cids))
        drv = b.driven_nodes + n0 + 1
        subs.append((f"{b.name}_driven", drv, (), ()))
        v = b.driven_velocity
        if not np.allclose(v, v[0]):
            raise SystemExit(f"peers (Kratos): {b.name}: one velocity for all driven nodes")
        constraints.append({
            "python_module": "assign_vector_variable_process",
            "kratos_module": "KratosMultiphysics",
            "process_name": "AssignVectorVariableProcess",
            "Parameters": {"model_part_name": f"Structure.{b.name}_driven",
                           "variable_name": "DISPLACEMENT", "constrained": [True] * 3,
                           "value": [f"{c!r}*t" if c else 0.0 for c in map(float, v[0])],
                           "interval": [0.0, "End"]}})
        mats.append({"model_part_name": f"Structure.{b.name}", "properties_id": k,
                     "Material": {"constitutive_law": {"name": "LinearElastic3DLaw"},
                                  "Variables": {"YOUNG_MODULUS": b.E, "POISSON_RATIO": b.nu,
                                                "DENSITY": 1.0}, "Tables": {}}})
        n0, e0, c0 = n0 + len(b.points), e0 + len(b.cells), c0 + len(b.faces)
    L += _block("Nodes", nodes) + _block("Elements SmallDisplacementElement3D4N", elems)
    L += _block("Conditions SurfaceCondition3D3N", conds)
    for name, ids, eids, cids in subs:
        L += _sub(name, ids, eids, cids)  # the slave flag goes on its conditions too
    all_nodes = np.concatenate([s[1] for s in subs if not s[0].endswith("_driven")])
    all_conds = np.concatenate([s[3] for s in subs if not s[0].endswith("_driven")])
    L += _sub("Contact_Part", all_nodes, (), all_conds)
    (out / "mortar.mdpa").write_text("\n".join(L) + "\n")
    (out / "materials.json").write_text(json.dumps({"properties": mats}, indent=1))
    names = [b.name for b in case.bodies]
    params = {
        "problem_data": {"problem_name": "mortar", "parallel_type": "OpenMP", "echo_level": 0,
                         "start_time": 0.0, "end_time": case.steps * case.dt},
        "solver_settings": {
            "solver_type": "Static", "model_part_name": "Structure", "domain_size": 3,
            "echo_level": 0, "analysis_type": "non_linear",
            "time_stepping": {"time_step": case.dt},
            "model_import_settings": {"input_type": "mdpa",
                                      "input_filename": str(out / "mortar")},
            "material_import_settings": {"materials_filename": str(out / "materials.json")},
            "contact_settings": {"mortar_type": "ALMContactFrictionless",
                                 "use_mixed_ulm_solver": False},
            "line_search": False, "convergence_criterion": "contact_residual_criterion",
            "displacement_relative_tolerance": TOL_REL, "displacement_absolute_tolerance": TOL_ABS,
            "residual_relative_tolerance": TOL_REL, "residual_absolute_tolerance": TOL_ABS,
            "max_iteration": MAX_ITERATIONS,
            "problem_domain_sub_model_part_list": names,
            "processes_sub_model_part_list": [f"{n}_driven" for n in names] + ["Contact_Part"],
            "linear_solver_settings": {"solver_type": "LinearSolversApplication.sparse_lu"}},
        "processes": {
            "constraints_process_list": constraints, "loads_process_list": [],
            "contact_process_list": [{
                "python_module": "alm_contact_process",
                "kratos_module": "KratosMultiphysics.ContactStructuralMechanicsApplication",
                "process_name": "ALMContactProcess",
                "Parameters": {"model_part_name": "Structure",
                               "contact_model_part": {"0": ["Contact_Part"]},
                               "assume_master_slave": {"0": [slave]},
                               "contact_type": "Frictionless"}}]},
        "output_processes": {}}
    path = out / "parameters.json"
    path.write_text(json.dumps(params, indent=1))
    return path


def command(params: Path, driven: str) -> list[str]:
    """The driver on ``params``; it prints ``RESULT {json}`` (forces per step of the
    sub model part ``driven``_driven, Newton iterations per step)."""
    return [str(PYTHON), str(DRIVER), str(params), f"Structure.{driven}_driven"]

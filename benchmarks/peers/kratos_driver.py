"""Run a Kratos structural analysis (``parameters.json``) and print, after the last step,
``RESULT {"forces": [[fx, fy, fz] per step], "iterations": [...]}``: the total
REACTION [N] of the nodes of the sub model part given second, and each step's Newton
iterations. Runs in the Kratos venv (``.venv-peers``), not tetcontact's."""

import json
import sys

import KratosMultiphysics as KM
import KratosMultiphysics.ContactStructuralMechanicsApplication  # noqa: F401
import KratosMultiphysics.LinearSolversApplication  # noqa: F401
import KratosMultiphysics.StructuralMechanicsApplication  # noqa: F401
from KratosMultiphysics.StructuralMechanicsApplication.structural_mechanics_analysis import (
    StructuralMechanicsAnalysis,
)


class Recorded(StructuralMechanicsAnalysis):
    """The analysis, recording the driven nodes' reaction after every step."""

    def __init__(self, model, params, driven):
        super().__init__(model, params)
        self.driven, self.forces, self.iterations = driven, [], []

    def FinalizeSolutionStep(self):
        super().FinalizeSolutionStep()
        part = self.model[self.driven]
        f = [0.0, 0.0, 0.0]
        for node in part.Nodes:
            r = node.GetSolutionStepValue(KM.REACTION)
            f = [f[0] + r[0], f[1] + r[1], f[2] + r[2]]
        self.forces.append(f)
        info = self._GetSolver().GetComputingModelPart().ProcessInfo
        self.iterations.append(info[KM.NL_ITERATION_NUMBER])


def main() -> None:
    KM.Logger.GetDefaultOutput().SetSeverity(KM.Logger.Severity.WARNING)
    with open(sys.argv[1]) as fh:
        params = KM.Parameters(fh.read())
    stage = Recorded(KM.Model(), params, sys.argv[2])
    stage.Run()
    print("RESULT " + json.dumps({"forces": stage.forces, "iterations": stage.iterations}))


if __name__ == "__main__":
    main()

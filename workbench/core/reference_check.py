"""Is a converged answer right? The study's exact reference of the same model decides, not the solver.

A Newton solve can converge to a number the discretisation gets wrong: P1
tetrahedra one element through a nearly incompressible shell (1 % off in the
inflation), or sliver cells of an unstructured mesh of an ultrathin shell
(71 % off at R_O/R_I = 1.002, h = 0.08 R_I). Where a study compares with an
exact or independent solution of the same model (``Study.exact_reference``;
not the linear theory of a nonlinear problem, which differs by physics), the
largest relative error against it is checked against
``study.reference_tolerance``; the summary says whether it passed and run.log
warns when it did not.

The default, 1e-3, separates the two groups of docs/hard_cases.md: adequate
discretisations are within a few 1e-4 of these references, the inadequate
ones at a few 1e-3 or more.
"""

from __future__ import annotations


def reference_check(scene, error: dict) -> dict | None:
    """The check of a converged summary's ``error`` against its study's exact reference (None: it has none,
    or the shell has a shape imperfection, which the spherical references do not model)."""
    from workbench.studies.registry import study

    if getattr(scene.geometry, "imperfection", 0.0):
        return None
    name, tolerance = study(scene.study.type).exact_reference, scene.study.reference_tolerance
    errors = {key: value for key, value in (error or {}).get(name, {}).items() if value is not None}
    if not errors:
        return None
    worst = max(errors, key=errors.get)
    return {"reference": name, "quantity": worst, "error": errors[worst], "tolerance": tolerance,
            "passed": errors[worst] <= tolerance}


def warning(check: dict) -> str:
    """The run.log line for a failed check: what is off, by how much, what to try."""
    return (f"warning: discretisation check failed: {check['quantity']} is {check['error']:.2e} off its exact "
            f"reference {check['reference']} (tolerance study.reference_tolerance = {check['tolerance']:g}); the solver "
            f"converged but the discretisation does not resolve this case: refine geometry.mesh_size, use "
            f"solver.element_degree = 2, or for a very thin shell geometry.thickness_layers = 1")

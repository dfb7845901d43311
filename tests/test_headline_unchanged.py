"""The headline scenes' summaries are the numbers the workbench gave before its package was restructured.

Regression values, not evidence of correctness: tests/data/headline_before_restructure.json holds, per
scene, every leaf of ``results``, ``reference`` and ``error`` of the summaries written by the commit before
the restructure (19b04f8), except the scenes the file's ``changed_since`` names: those were regenerated when
their physics changed on purpose, for the reason it gives. The independent checks of those numbers (1D and
linear references, exact sphere modes) live in the other tests. Each scene runs serially through the command line, without plots
or fields (they do not change a number: checked on 19b04f8 itself).

Regenerate the file from a directory of summaries, ``<dir>/<scene>/summary.json``:

    .venv/bin/python tests/test_headline_unchanged.py DIR
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data" / "headline_before_restructure.json"
SECTIONS = ("results", "reference", "error")
SCENES = ("inflation", "collapse", "modes", "lc_shell", "open_angle_equilibrated", "bubble_in_liquid")
#: Each time step's Newton solve stops at an estimated error of study.newton_step_tolerance of |u| with one
#: Jacobian for many iterations, which moves the collapse's numbers by a few 1e-8 (benchmarks/collapse.py); the
#: values of 19b04f8 were solved to round-off, so the collapse is run by full Newton to round-off here: the
#: comparison stays one of round-off.
ROUND_OFF_SOLVE = {"collapse": ["study.newton_step_tolerance=0", "study.refactor_every=1"]}
RELATIVE = 1e-9
#: The collapse's time steps now take another path of Newton iterates (one Jacobian kept until the residual
#: contracts slowly, the lifting skipped): solved to round-off again, its states agree with 19b04f8's to about
#: 1e-11 absolute, which moves the relative errors (small differences) and the non-spherical amplitudes (seeded
#: near 1e-9 and grown 1e3-1e4 times) by up to 4.4e-7 of themselves (measured); the collapse time itself by 1e-11.
SCENE_RELATIVE = {"collapse": 1e-6}
ABSOLUTE = 1e-15  # below this, a difference is round-off of a quantity that is zero
#: Leaves that count the solver's work (added after 19b04f8; the round-off solve changes them by construction).
SOLVER_COUNTERS = ("results.newton_iterations_per_step", "results.newton_iterations_max", "results.jacobians")
#: SLEPc's relative tolerance. A converged pair's residual estimate below it is round-off, and moves with the
#: summation order of the BLAS (one thread or two: up to 7x on residuals of 1e-15); errors and the spreads of
#: degenerate groups, differences of frequencies, move by some 1e-12 with it and are compared to it absolutely
#: (the frequencies themselves stay within RELATIVE).
EIGEN_TOLERANCE = 1e-10


def leaves(summary: dict) -> dict[str, object]:
    """Every leaf under ``results``, ``reference`` and ``error``, keyed by its dotted path (list items by index)."""
    out: dict[str, object] = {}

    def walk(path: str, value) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f"{path}.{key}", item)
        elif isinstance(value, list):
            for index, item in enumerate(value):
                walk(f"{path}.{index}", item)
        else:
            out[path] = value

    for section in SECTIONS:
        walk(section, summary.get(section, {}))
    return out


def round_off_time(key: str, expected: dict[str, object], actual: dict[str, object]) -> bool:
    """Whether ``key`` is the time of a degree amplitude's min or max where that degree is round-off (its max below
    ABSOLUTE before and now, as an octant's odd degrees): the time of noise, which any change of round-off moves."""
    degree, _, leaf = key.rpartition(".")
    if leaf not in ("time_of_min", "time_of_max") or ".degrees." not in degree:
        return False
    return all(isinstance(d.get(f"{degree}.max"), float) and abs(d[f"{degree}.max"]) < ABSOLUTE for d in (expected, actual))


def mismatches(expected: dict[str, object], actual: dict[str, object], relative: float = RELATIVE) -> list[str]:
    """The leaves that differ: numbers beyond RELATIVE (or ABSOLUTE near zero; errors and spreads EIGEN_TOLERANCE),
    anything else not equal; the times of round-off amplitudes, converged eigen residuals and solver counters are
    not compared."""
    found = [f"{key}: missing" for key in expected if key not in actual]
    found += [f"{key}: new leaf {actual[key]!r}" for key in actual if key not in expected and key not in SOLVER_COUNTERS]
    for key, want in expected.items():
        if key not in actual or key in SOLVER_COUNTERS or round_off_time(key, expected, actual):
            continue
        got = actual[key]
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (want, got))
        leaf = key.rpartition(".")[2]
        if numbers and leaf == "residual" and max(got, want) <= EIGEN_TOLERANCE:
            continue
        absolute = EIGEN_TOLERANCE if leaf in ("error", "omega_spread") or key.startswith("error.") else ABSOLUTE
        if numbers:
            if not math.isclose(got, want, rel_tol=relative, abs_tol=absolute):
                found.append(f"{key}: {got!r}, before {want!r} (relative {abs(got - want) / max(abs(want), 1e-300):.1e})")
        elif got != want:
            found.append(f"{key}: {got!r}, before {want!r}")
    return found


@pytest.mark.full
@pytest.mark.parametrize("name", SCENES)
def test_headline_summary_unchanged(tmp_path, name):
    """Every leaf equals the value before the restructure to 1e-9 relative (the collapse's 1e-6, SCENE_RELATIVE;
    1e-15 absolute near zero)."""
    from conftest import REPO, command

    expected = json.loads(DATA.read_text())["scenes"][name]
    out = tmp_path / name
    result = command(["run", str(REPO / "runs" / f"{name}.toml"), "--out", str(out), "--quiet",
                      "--set", "output.plots=false", "--set", "output.fields=false",
                      *[arg for setting in ROUND_OFF_SOLVE.get(name, []) for arg in ("--set", setting)]])
    assert result.returncode == 0, result.stderr[-2000:]
    actual = leaves(json.loads((out / "summary.json").read_text()))
    problems = mismatches(expected, actual, SCENE_RELATIVE.get(name, RELATIVE))
    assert not problems, f"runs/{name}.toml differs from 19b04f8:\n" + "\n".join(problems)


def write_data(directory: Path) -> None:
    """Write DATA from ``directory/<scene>/summary.json`` for every scene in SCENES."""
    data = {
        "note": ("Regression values: the results, reference and error leaves of the summaries written by commit "
                 "19b04f8 (the last commit before the package restructure) for runs/<scene>.toml, serial; numbers "
                 "are compared to 1e-9 relative (1e-15 absolute), flags, names and nulls exactly. They "
                 "show that the restructure changed no number; the independent checks of these numbers live in "
                 "the other tests."),
        "commit": "19b04f8",
        "scenes": {name: leaves(json.loads((directory / name / "summary.json").read_text())) for name in SCENES},
    }
    DATA.parent.mkdir(parents=True, exist_ok=True)
    DATA.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    write_data(Path(sys.argv[1]))

"""A pvbatch call that aborts (VTK's abort when its X display cannot be opened, as when two xvfb-run -a calls take
the same display at once) is started once more; one that aborts twice fails with its status."""

from __future__ import annotations

import sys

import pytest

from workbench.post.renders import Frame, Rendering

#: A stand-in for pvbatch: aborts while the marker file is missing (creating it), else writes the frame's PNG.
ABORT_ONCE = """
import os, sys
marker, png = sys.argv[1], sys.argv[2]
if not os.path.exists(marker):
    open(marker, "w").close()
    os.abort()
open(png, "wb").write(b"\\x89PNG\\r\\n\\x1a\\n")
"""
ABORT_ALWAYS = "import os; os.abort()"


@pytest.mark.fast
def test_an_aborted_render_is_drawn_again(tmp_path):
    notes = []
    frame = Frame(0.0, "shell_release.png", "release")
    argv = [sys.executable, "-c", ABORT_ONCE, str(tmp_path / "aborted-once"), str(tmp_path / frame.png)]
    assert Rendering(argv, tmp_path, [frame], notes.append).wait() == [frame.png]
    assert any("aborted" in note and "drawing again" in note for note in notes), notes


@pytest.mark.fast
def test_a_render_that_aborts_twice_fails_with_its_status(tmp_path):
    notes = []
    frame = Frame(0.0, "shell_release.png", "release")
    with pytest.raises(RuntimeError, match="pvbatch failed"):
        Rendering([sys.executable, "-c", ABORT_ALWAYS], tmp_path, [frame], notes.append).wait()
    assert len([note for note in notes if "drawing again" in note]) == 1
    assert not (tmp_path / frame.png).exists()

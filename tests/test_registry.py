"""The study registry: one Study per study.type, each declaring its own facts (workbench.studies)."""

import copy

import pytest

from test_scene import VALID
from workbench.core.scene_format import scene_from_dict, schema
from workbench.core.schema import Field
from workbench.studies import registry
from workbench.studies.base import Study
from workbench.studies.time_stepping import TIME_STEPPING


def test_one_study_per_type_in_the_scene_order():
    """The registry lists every study.type the scene accepts, once, in the order the scene reference gives."""
    names = [s.name for s in registry.STUDIES]
    study_type = next(f for f in schema().fields if f.key == "study.type")
    assert names == list(study_type.kind)
    assert all(isinstance(s, Study) and registry.study(s.name) is s for s in registry.STUDIES)
    with pytest.raises(KeyError, match="no study 'inflate'.*'inflation'"):
        registry.study("inflate")


def test_study_rows_are_its_own():
    """A study's fields are study.* rows without a study.type condition (the schema adds it); a row two studies
    share is the same object in both, so it cannot drift."""
    by_key: dict[str, Field] = {}
    for s in registry.STUDIES:
        assert len({f.key for f in s.fields}) == len(s.fields), s.name
        for f in s.fields:
            assert f.section == "study" and f.doc and (f.when is None or f.when[0] != "study.type"), f.key
            assert by_key.setdefault(f.key, f) is f, f.key
    steps = len(TIME_STEPPING)
    assert registry.study("rupture").fields[1:] == TIME_STEPPING == registry.study("collapse").fields[:steps]


def test_scope_is_checked_against_the_study():
    """check_scope refuses a sector the study does not mesh and a material model it does not solve, naming both."""
    def scene(study_type: str):
        raw = copy.deepcopy(VALID)
        raw["study"]["type"] = study_type
        return scene_from_dict(raw)

    registry.check_scope(scene("inflation"), registry.study("inflation"))
    with pytest.raises(ValueError, match=r"geometry\.sector: study 'open-angle' meshes 'open-quarter', not 'octant'"):
        registry.check_scope(scene("open-angle"), registry.study("open-angle"))
    with pytest.raises(ValueError, match=r"material\.model: study 'lc-trends' solves 'liquid-crystal', not 'neo-hookean'"):
        registry.check_scope(scene("lc-trends"), registry.study("lc-trends"))

"""The mutation check's edits still apply to the current sources (the check itself: mutants.py)."""
import pytest

from mutants import MUTANTS, ROOT, apply


@pytest.mark.parametrize("name", list(MUTANTS))
def test_mutant_edit_applies_once(name, tmp_path):
    m = MUTANTS[name]
    (tmp_path / m.file).parent.mkdir(parents=True)
    (tmp_path / m.file).write_text((ROOT / m.file).read_text())
    apply(m, tmp_path)
    assert (tmp_path / m.file).read_text() != (ROOT / m.file).read_text()
    for f in m.first:
        assert (ROOT / f.split("::")[0]).is_file(), f

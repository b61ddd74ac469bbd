"""strength, dynamometer and export-equations write several files into a folder: a file of the same
name that lbmsk did not write is never replaced (exit 2, one line, nothing written), an earlier
lbmsk run is, and so is nothing a user edited since (issue 24, data loss)."""

from __future__ import annotations

import pytest
from conftest import REPO

from lbmsk.cli.main import main
from lbmsk.io.output_paths import OUTPUTS_RECORD, written_by_lbmsk

SUBJECT = ["--subject", str(REPO / "data" / "examples" / "subject.toml")]
COMMANDS = {
    "strength": (["strength", *SUBJECT], "peak_torques.csv"),
    "dynamometer": (["dynamometer", *SUBJECT, "--dof", "KFE", "--side", "r", "--direction", "pos", "--test", "isometric",
                     "--angles", "3"], "isometric.csv"),
    "export-equations": (["export-equations", *SUBJECT, "--no-c"], "lbmsk_mass_matrix.casadi"),
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_users_file_is_kept_and_an_earlier_run_replaced(tmp_path, capsys, command):
    argv, name = COMMANDS[command]
    if command == "export-equations":
        pytest.importorskip("casadi")
    out = tmp_path / "out"
    out.mkdir()
    mine = out / name
    mine.write_text("mine\n")
    capsys.readouterr()
    assert main([*argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: ") and err.count("\n") == 1 and "not written by lbmsk" in err, err
    assert mine.read_text() == "mine\n" and sorted(p.name for p in out.iterdir()) == [name]

    mine.unlink()
    assert main([*argv, "-o", str(out)]) == 0  # a fresh folder of lbmsk's
    assert written_by_lbmsk(out / name) and (out / OUTPUTS_RECORD).is_file()
    assert main([*argv, "-o", str(out)]) == 0  # its own earlier run is replaced

    with open(out / name, "ab") as stream:  # the user edits a result: it is theirs now
        stream.write(b"\n")
    assert not written_by_lbmsk(out / name)
    capsys.readouterr()
    assert main([*argv, "-o", str(out)]) == 2
    assert "not written by lbmsk" in capsys.readouterr().err

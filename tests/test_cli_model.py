"""``supercav-ctrl`` entry point and the ``model`` subcommand."""

import subprocess
import sys

from supercav_ctrl import __version__
from supercav_ctrl.cli.main import main


def test_model_prints_table_trim_and_eigenvalues(capsys):
    assert main(["model"]) == 0
    out = capsys.readouterr().out
    for text in ("22.7005", "3.95605", "2722.45", "1.64064", "kg m^2", "N/rad",
                 "delta_e = +0.099326 rad", "delta_c = -0.032135 rad",
                 "+4.732101 +30.809621j", "unstable"):
        assert text in out


def test_model_with_mass_change_and_variant(capsys):
    assert main(["model", "--mass-change", "2.3"]) == 0
    out = capsys.readouterr().out
    assert "mass 25.0005 kg" in out
    assert main(["model", "--variant", "appendix-a"]) == 0
    assert "'appendix-a'" in capsys.readouterr().out


def test_model_bad_mass_change_is_one_line_exit_2(capsys):
    assert main(["model", "--mass-change", "-30"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--mass-change" in err and "-22.7005" in err


def test_unknown_variant_is_a_usage_error(capsys):
    assert main(["model", "--variant", "paper"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_help_and_version():
    out = subprocess.run([sys.executable, "-m", "supercav_ctrl.cli.main", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "model" in out
    out = subprocess.run([sys.executable, "-m", "supercav_ctrl.cli.main", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert __version__ in out


def test_quiet(capsys):
    assert main(["model", "--quiet"]) == 0
    assert capsys.readouterr().out == ""

"""Readers of identification.data: good files and every kind of bad input."""
import math

import numpy as np
import pytest

from identification.data import (DataFormatError, mirror_symmetric_polar, normal_chord_to_lift_drag,
                                 read_aerodyn_polar, read_glasgow_run, read_openfoam_force_coefficients,
                                 read_polar, read_polar_csv, read_time_history_csv, read_xfoil_polar)

DATA = "cases/data"


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_critzos_polar():
    polar = read_polar_csv(f"{DATA}/quasistatic/naca0012_critzos_tn3361.csv")
    assert len(polar) == 113 and polar.cm is not None
    assert polar.alpha[0] == pytest.approx(-math.pi) and polar.alpha[-1] == pytest.approx(math.pi)
    assert polar.cl[np.argmin(abs(polar.alpha_deg - 10))] == pytest.approx(1.0337)


def test_mirroring_is_explicit():
    path = f"{DATA}/quasistatic/naca0012_sheldahl_klimas_re360000.csv"
    half = read_polar_csv(path)
    assert half.alpha.min() >= 0 and not half.mirrored
    full = read_polar_csv(path, mirror_symmetric=True)
    assert full.mirrored and full.alpha.min() < -3.0
    i = np.argmin(abs(full.alpha_deg - 30))
    j = np.argmin(abs(full.alpha_deg + 30))
    assert full.cl[j] == -full.cl[i] and full.cd[j] == full.cd[i]
    with pytest.raises(ValueError, match="0..180"):
        mirror_symmetric_polar(full)


def test_glasgow_run_metadata_and_conversion():
    record = read_glasgow_run(f"{DATA}/transient/glasgow_naca0012_11012702.csv")
    assert record.frequency_hz == 2.33 and record.airspeed == 40.067 and record.semichord == 0.275
    assert record.reduced_frequency == pytest.approx(0.10048, rel=1e-3)
    assert np.allclose(np.diff(record.time), 1 / (128 * 2.33)) and record.periodic
    cl, cd = normal_chord_to_lift_drag(record.alpha, record.cn, record.ct)
    assert np.allclose(record.cl, cl) and np.allclose(record.normal_force(), record.cn)
    # cn recovered from cl, cd
    assert np.allclose(cl * np.cos(record.alpha) + cd * np.sin(record.alpha), record.cn)


def test_lift_drag_sign_convention():
    cl, cd = normal_chord_to_lift_drag(math.radians(90), 1.0, 0.2)
    assert cl == pytest.approx(0.2) and cd == pytest.approx(1.0)


def test_other_formats(tmp_path):
    aerodyn = write(tmp_path, "polar.dat", "! AeroDyn v15\n 0.5   Re\n 3   NumAlf  ! rows\n!  Alpha Cl Cd Cm\n"
                    "!  (deg) (-) (-) (-)\n -10 -1.0 0.02 0.01\n 0 0.0 0.01 0.0\n 10 1.0 0.02 -0.01\n")
    polar = read_aerodyn_polar(aerodyn)
    assert list(polar.alpha_deg) == [-10, 0, 10] and polar.cm[0] == 0.01 and polar.reynolds == 5e5
    xfoil = write(tmp_path, "xf.txt", " XFOIL polar\n Mach = 0.000 Re = 0.300 e 6 Ncrit = 9\n"
                  "  alpha    CL        CD       CDp       CM     Top_Xtr  Bot_Xtr\n"
                  " ------ -------- --------- --------- -------- -------- --------\n"
                  " -5.000  -0.5000   0.01000   0.00400  -0.0010   1.0000   0.1000\n"
                  "  0.000   0.0000   0.00800   0.00300   0.0000   0.5000   0.5000\n"
                  "  5.000   0.5000   0.01000   0.00400   0.0010   0.1000   1.0000\n")
    polar = read_polar(xfoil)
    assert polar.reynolds == pytest.approx(3e5) and polar.cd[1] == 0.008 and polar.cm[2] == 0.001
    foam = write(tmp_path, "coefficient.dat", "# Force coefficients\n# dragDir : (1 0 0)\n"
                 "# Time\tCd\tCd(f)\tCd(r)\tCl\tCl(f)\tCl(r)\tCmPitch\n"
                 "0.01\t0.1\t0\t0\t0.5\t0\t0\t-0.01\n0.02\t0.12\t0\t0\t0.6\t0\t0\t-0.02\n")
    record = read_openfoam_force_coefficients(foam, alpha_deg=lambda t: 10 + 100 * t, semichord=0.1, airspeed=10)
    assert record.cl[1] == 0.6 and record.cm[0] == -0.01 and record.alpha_deg[1] == pytest.approx(12)
    history = write(tmp_path, "run.csv", "time_s,alpha_deg,cl,cd\n0,5,0.5,0.01\n0.1,6,0.6,0.012\n0.2,7,0.7,0.02\n")
    record = read_time_history_csv(history, semichord=0.1, airspeed=10, frequency_hz=1.0)
    assert record.reduced_frequency == pytest.approx(2 * math.pi * 0.1 / 10) and not record.periodic


GOOD_POLAR = "alpha_deg,cl,cd,cm\n-10,-1.0,0.02,0.0\n0,0.0,0.01,0.0\n10,1.0,0.02,0.0\n"


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("alpha_deg,cl,cm\n0,0,0\n10,1,0\n20,1,0\n", r"line 1 \(header\): missing column.*'cd'"),
    ("alpha_deg,cl,cd\n0,0,0.01\n10,nan,0.02\n20,1,0.1\n", r"line 3, column 'cl'.*not finite"),
    ("alpha_deg,cl,cd\n0,0,0.01\n10,abc,0.02\n20,1,0.1\n", r"line 3, column 'cl': not a number"),
    ("alpha_deg,cl,cd\n0,0,0.01\n10,1\n20,1,0.1\n", r"line 3, column 'cd': missing value"),
    ("alpha_deg,cl,cd\n-0.2,-1,0.02\n0,0,0.01\n0.2,1,0.02\n", r"column 'alpha_deg'.*looks like\s+radians"),
    ("alpha_deg,cl,cd\n0,0,0.01\n10,1,0.02\n10,1,0.03\n", r"line \d, column 'alpha_deg': not increasing"),
    ("alpha_deg,cl,cd\n", "no data rows"),
])
def test_polar_csv_rejects_bad_input(tmp_path, text, match):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(DataFormatError, match=match) as error:
        read_polar_csv(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("time_s,alpha_deg,cl\n0,5,0.5\n0.2,6,0.6\n0.1,7,0.7\n", r"line 4, column 'time_s': not increasing"),
    ("time_s,alpha_deg,cl\n0,5,0.5\n0.1,6,inf\n0.2,7,0.7\n", r"line 3, column 'cl'.*not finite"),
    ("time_s,alpha_deg,cd\n0,5,0.5\n0.1,6,0.6\n0.2,7,0.7\n", r"missing column 'cl'"),
    ("alpha_deg,cl\n5,0.5\n6,0.6\n7,0.7\n", r"missing column 'time_s' or 'phase_rad'"),
    ("time_s,alpha_deg,cl\n0,0.1,0.5\n0.1,0.2,0.6\n0.2,0.3,0.7\n", "looks like\\s+radians"),
    ("phase_rad,alpha_deg,cn,ct\n0,5,0.5,0\n0.1,6,0.6,0\n", "frequency_hz"),
])
def test_time_history_rejects_bad_input(tmp_path, text, match):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(DataFormatError, match=match) as error:
        read_time_history_csv(path, semichord=0.1, airspeed=10)
    assert str(path) in str(error.value)


def test_other_readers_reject_bad_input(tmp_path):
    with pytest.raises(DataFormatError, match=r"line 5, column 'cl'"):
        read_aerodyn_polar(write(tmp_path, "a.dat", "x\n 3 NumAlf\n -10 -1 0.02\n 0 0 0.01\n 10 nan 0.02\n"))
    with pytest.raises(DataFormatError, match="3 rows announced, 2 found"):
        read_aerodyn_polar(write(tmp_path, "b.dat", "x\n 3 NumAlf\n -10 -1 0.02\n 0 0 0.01\n"))
    with pytest.raises(DataFormatError, match="empty"):
        read_xfoil_polar(write(tmp_path, "c.txt", "\n"))
    with pytest.raises(DataFormatError, match="no header line naming 'alpha'"):
        read_xfoil_polar(write(tmp_path, "d.txt", "1 2 3\n"))
    with pytest.raises(DataFormatError, match=r"line 4, column 'time': not increasing"):
        read_openfoam_force_coefficients(write(tmp_path, "e.dat", "# Time Cd Cl\n0.1 0.1 0.5\n0.3 0.1 0.5\n0.2 0.1 0.5\n"),
                                         alpha_deg=[5, 6, 7], semichord=0.1, airspeed=10)
    with pytest.raises(DataFormatError, match=r"header\): missing column.*'cl'"):
        read_openfoam_force_coefficients(write(tmp_path, "f.dat", "# Time Cd\n0.1 0.1\n0.2 0.1\n"),
                                         alpha_deg=[5, 6], semichord=0.1, airspeed=10)
